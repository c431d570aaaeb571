// bench helper: coverage of the calibration's 95 % intervals over many
// synthetic data sets (the test suite checks 30 seeds; this measures more). For
// each law: N synthetic fields (calibration/synthetic.h, mu noise 0.01, 242
// selected bins), the true family and form fitted by weighted least squares,
// and the fraction of seeds whose interval holds the truth.
//   calibration_coverage [N]
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "calibration/candidates.h"
#include "calibration/fit_models.h"
#include "calibration/selection.h"
#include "calibration/synthetic.h"

using namespace shearband;
using namespace shearband::calibration;

int
main(int argc, char **argv)
{
  const int                 seeds = argc > 1 ? std::atoi(argv[1]) : 200;
  law::StretchedExponential se;
  se.mu_max.mu_max                 = 0.4;
  se.gamma_dot_0                   = 0.05;
  se.alpha                         = 0.5;
  law::StretchedExponential se_exp = se;
  se_exp.mu_max.form               = law::YieldSurface::Form::exponential;
  se_exp.mu_max.mu_max             = 0.35;
  se_exp.mu_max.delta              = 0.15;
  se_exp.mu_max.p_0                = 150;
  law::RateIndependent ri;
  ri.mu_max.form   = law::YieldSurface::Form::linear;
  ri.mu_max.mu_max = 0.3;
  ri.mu_max.slope  = 2e-4;
  struct Case
  {
    std::string name;
    law::Law    law;
  };
  const std::vector<Case> cases = {
    {"stretched_exponential (constant mu_max)", se},
    {"stretched_exponential (exponential mu_max)", se_exp},
    {"mu_of_I", law::MuOfI{0.3, 0.6, 0.005, 0.0022, 2000}},
    {"power_law", law::PowerLaw{0.35, 1.0, 0.05}},
    {"rate_independent (linear mu_max)", ri}};
  std::printf(
    "| law | parameter | truth | coverage of the 95 %% interval (%d seeds) | mean (estimate - truth) / stderr |\n",
    seeds);
  std::printf("|---|---|---|---|---|\n");
  for (const Case &c : cases)
    {
      std::map<std::string, int>    covered;
      std::map<std::string, double> truth_of, z_sum;
      int                           failed = 0;
      for (int s = 1; s <= seeds; ++s)
        {
          SyntheticOptions o;
          o.seed                  = 1000 + s;
          const Selection     sel = select_bins(synthetic_fields(c.law, o),
                                            SelectionOptions{},
                                            "synthetic");
          std::vector<double> mu, w;
          const FitData       d     = fit_data(sel, o.d_mean, o.rho_p, mu, w);
          const std::string   model = law::model_name(c.law);
          ModelSpec           spec;
          if (const auto *l = std::get_if<law::StretchedExponential>(&c.law))
            spec = stretched_exponential_model(
              d,
              l->mu_max.form == law::YieldSurface::Form::exponential ?
                YieldForm::exponential :
                YieldForm::constant);
          else if (std::holds_alternative<law::RateIndependent>(c.law))
            spec = yield_surface_model(d, YieldForm::linear);
          else if (std::holds_alternative<law::MuOfI>(c.law))
            spec = mu_of_I_model(d);
          else
            spec = power_law_model(d);
          nlohmann::json truth = law::parameters_to_json(c.law);
          if (model == "power_law")
            {
              const auto fitted =
                std::get<law::PowerLaw>(spec.to_law(Eigen::Vector2d(1.0, 1.0)));
              truth["mu_ref"] = 0.35 * std::pow(fitted.gamma_dot_ref, 0.05);
            }
          try
            {
              const FitResult r = fit_least_squares(spec.problem(mu, w));
              for (std::size_t j = 0; j < r.names.size(); ++j)
                {
                  const double v       = truth[r.names[j]].get<double>();
                  truth_of[r.names[j]] = v;
                  covered[r.names[j]] += r.lower[j] <= v && v <= r.upper[j];
                  z_sum[r.names[j]] += (r.theta[j] - v) / r.stderr_[j];
                }
            }
          catch (const std::exception &e)
            {
              ++failed;
            }
        }
      for (const auto &[name, k] : covered)
        std::printf("| %s | %s | %g | %.3f | %+.3f |\n",
                    c.name.c_str(),
                    name.c_str(),
                    truth_of[name],
                    double(k) / (seeds - failed),
                    z_sum[name] / (seeds - failed));
      if (failed)
        std::printf("| %s | (%d fits failed) | | | |\n",
                    c.name.c_str(),
                    failed);
    }
  // The lower envelope of the anisotropy (quantile regression, tau = 0.05,
  // pairs bootstrap with 100 replicates): a = a_lb (1 + 0.1 X), X ~ Exp(1), so
  // the 0.05 quantile is a_lb (1 - 0.1 ln 0.95): a_max x 1.00513, gamma_dot_0
  // and alpha as generated.
  const int                     qseeds = std::max(1, seeds / 4);
  std::map<std::string, int>    qcovered;
  std::map<std::string, double> qtruth  = {{"a_max",
                                            0.4 * (1 - 0.1 * std::log(0.95))},
                                           {"gamma_dot_0", 0.05},
                                           {"alpha", 0.5}};
  int                           qfailed = 0;
  for (int s = 1; s <= qseeds; ++s)
    {
      SyntheticOptions o;
      o.seed = 5000 + s;
      const Selection sel =
        select_bins(synthetic_fields(se, o), SelectionOptions{}, "synthetic");
      FitData             d;
      std::vector<double> a;
      for (const auto &b : sel.bins)
        d.gamma_dot.push_back(b.gamma_dot), d.p.push_back(b.p),
          a.push_back(b.a);
      try
        {
          const ModelSpec lb = lower_bound_model(d);
          const FitResult r =
            fit_quantile(lb.problem(a, std::vector<double>(a.size(), 1.0)),
                         0.05);
          for (std::size_t j = 0; j < r.names.size(); ++j)
            qcovered[r.names[j]] += r.lower[j] <= qtruth[r.names[j]] &&
                                    qtruth[r.names[j]] <= r.upper[j];
        }
      catch (const std::exception &e)
        {
          ++qfailed;
          std::fprintf(stderr, "seed %d: %s\n", 5000 + s, e.what());
        }
    }
  std::printf(
    "\n| lower envelope (tau = 0.05, bootstrap percentile intervals) | parameter | truth | coverage (%d seeds) |\n",
    qseeds);
  std::printf("|---|---|---|---|\n");
  for (const auto &[name, k] : qcovered)
    std::printf("| a_lb | %s | %g | %.3f |\n",
                name.c_str(),
                qtruth[name],
                double(k) / (qseeds - qfailed));
  if (qfailed)
    std::printf("| a_lb | (%d fits failed) | | |\n", qfailed);
  return 0;
}
