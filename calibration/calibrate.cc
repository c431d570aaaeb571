#include "calibration/calibrate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <ostream>
#include <sstream>

#include "calibration/fit_models.h"
#include "calibration/fluidity.h"
#include "calibration/laws.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"
#include "common/json_file.h"

namespace shearband::calibration
{
  namespace
  {

    using nlohmann::json;

    const std::vector<std::string> families = law::stress_family_names();
    const std::vector<YieldForm>   forms    = {YieldForm::constant,
                                               YieldForm::linear,
                                               YieldForm::exponential};

    double
    median(std::vector<double> v)
    {
      if (v.empty())
        return NAN;
      std::sort(v.begin(), v.end());
      const std::size_t n = v.size();
      return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
    }

    json
    number(double x)
    {
      return std::isfinite(x) ? json(x) : json(nullptr);
    }

    json
    parameters_json(const FitResult &r)
    {
      json p = json::object();
      for (std::size_t j = 0; j < r.names.size(); ++j)
        p[r.names[j]] = number(r.theta[j]);
      return p;
    }

    json
    uncertainty_json(const FitResult &r)
    {
      json u = json::object();
      for (std::size_t j = 0; j < r.names.size(); ++j)
        u[r.names[j]] = {{"stderr", number(r.stderr_[j])},
                         {"ci95", {number(r.lower[j]), number(r.upper[j])}}};
      return u;
    }

    json
    correlation_json(const FitResult &r)
    {
      json c = json::array();
      for (Eigen::Index i = 0; i < r.covariance.rows(); ++i)
        {
          json row = json::array();
          for (Eigen::Index j = 0; j < r.covariance.cols(); ++j)
            row.push_back(
              number(r.covariance(i, j) /
                     std::sqrt(r.covariance(i, i) * r.covariance(j, j))));
          c.push_back(row);
        }
      return c;
    }

    // One fitted candidate law.
    struct Candidate
    {
      std::string model, form, status = "ok";
      FitResult   fit;
      law::Law    law;
      json yield_forms = json::array();  // the forms tried, with their AIC
      json extra       = json::object(); // fixed parameters and notes
      std::string weights;               // "" = the mu weights of the file
      bool
      ok() const
      {
        return status == "ok";
      }
    };

    // Weighted least squares of one spec, with its CV error.
    FitResult
    fit_spec(const ModelSpec           &spec,
             const std::vector<double> &y,
             const std::vector<double> &w,
             int                        folds,
             bool                       cv)
    {
      const FitProblem problem = spec.problem(y, w);
      FitResult        r       = fit_least_squares(problem);
      if (cv)
        r.cv_rmse = cross_validated_rmse(problem, folds);
      return r;
    }

    // A law the law.json reader accepts (mu_max > 0, mu_2 >= mu_s, mu_max(0) >
    // 0, ...).
    std::string
    law_check(const law::Law &l)
    {
      try
        {
          law::law_from_json(law::law_to_json(l), "fit");
        }
      catch (const InputError &e)
        {
          return e.what();
        }
      return "";
    }

    // A rate (or I) scale the fit ran to, far outside the data, is not resolved
    // by them: the stretched exponential (or mu(I)) is then flat over the
    // measured range.
    void
    check_scale(const FitResult           &r,
                const std::string         &name,
                const std::vector<double> &x)
    {
      double lo = INFINITY, hi = 0;
      for (double v : x)
        if (v > 0)
          lo = std::min(lo, v), hi = std::max(hi, v);
      for (std::size_t j = 0; j < r.names.size(); ++j)
        {
          if (r.names[j] == "alpha" && r.theta[j] < 0.02)
            {
              std::ostringstream m;
              m << "the fit ran to alpha = " << r.theta[j]
                << ": the data show no rise with the rate";
              throw NotIdentifiable("alpha", m.str());
            }
          if (r.names[j] != name)
            continue;
          if (!(r.theta[j] >= lo / 10 && r.theta[j] <= 10 * hi))
            {
              std::ostringstream m;
              m << "the fit ran to " << name << " = " << r.theta[j]
                << ", more than a factor 10 outside the measured range [" << lo
                << ", " << hi << "]: the data do not resolve "
                << (name == "p_0" ? "the curvature of the yield surface" :
                                    "the rise of the stress ratio");
              throw NotIdentifiable(name, m.str());
            }
        }
    }

    // Envelopes are yield surfaces: mu_max(p) > 0 at p = 0 (the laws' own
    // check).
    void
    check_yield_surface(const ModelSpec &spec, const FitResult &r)
    {
      const std::string bad = law_check(spec.to_law(r.theta));
      if (!bad.empty())
        throw NotIdentifiable(r.names[0], "not a valid yield surface: " + bad);
    }

    // stretched_exponential or rate_independent: every yield form, the best by
    // AIC. TRAIN (indices, empty = all) are the points the fit uses; the
    // held-out error is over all points either way.
    Candidate
    fit_with_forms(const std::string              &model,
                   const FitData                  &data,
                   const std::vector<double>      &y,
                   const std::vector<double>      &w,
                   int                             folds,
                   const std::vector<std::size_t> &train = {})
    {
      std::vector<bool> trainable;
      if (!train.empty())
        {
          trainable.assign(y.size(), false);
          for (const std::size_t i : train)
            trainable[i] = true;
        }
      Candidate best;
      best.model  = model;
      best.status = "";
      std::vector<std::string> failures;
      for (YieldForm form : forms)
        {
          const ModelSpec spec  = model == "rate_independent" ?
                                    yield_surface_model(data, form) :
                                    stretched_exponential_model(data, form);
          json            entry = {{"form", form_name(form)}};
          try
            {
              FitResult r = fit_least_squares(spec.problem(y, w), {}, train);
              const law::Law    l   = spec.to_law(r.theta);
              const std::string bad = law_check(l);
              if (!bad.empty())
                throw NotIdentifiable(r.names[0],
                                      "the fitted law is not valid: " + bad);
              if (model == "stretched_exponential")
                check_scale(r, "gamma_dot_0", data.gamma_dot);
              if (form == YieldForm::exponential)
                check_scale(r, "p_0", data.p);
              entry["aic"]        = r.aic;
              entry["rmse"]       = r.rmse;
              entry["parameters"] = parameters_json(r);
              entry["status"]     = "ok";
              // The held-out error of this form (a form whose folds cannot be
              // fitted is not chosen while another one can be).
              try
                {
                  r.cv_rmse = cross_validated_rmse(
                    spec.problem(y, w), folds, 12345, {}, trainable);
                  entry["cv_rmse"] = r.cv_rmse;
                }
              catch (const std::exception &e)
                {
                  entry["cv_rmse"] = nullptr;
                  entry["cv_status"] =
                    std::string("cross-validation failed: ") + e.what();
                }
              const bool cv_ok      = std::isfinite(r.cv_rmse),
                         best_cv_ok = std::isfinite(best.fit.cv_rmse);
              if (best.status.empty() || (cv_ok && !best_cv_ok) ||
                  (cv_ok == best_cv_ok && r.aic < best.fit.aic))
                {
                  best.status = "ok";
                  best.form   = form_name(form);
                  best.fit    = r;
                  best.law    = l;
                }
            }
          catch (const NotIdentifiable &e)
            {
              entry["status"] = std::string("not identifiable: ") + e.what();
              failures.push_back(e.what());
            }
          catch (const FitFailed &e)
            {
              entry["status"] = std::string("failed: ") + e.what();
              // Name the parameter that ran away, if one did.
              std::string why = e.what();
              if (e.last().size() == Eigen::Index(spec.names.size()))
                {
                  FitResult last;
                  last.names = spec.names;
                  last.theta = e.last();
                  try
                    {
                      if (model == "stretched_exponential")
                        check_scale(last, "gamma_dot_0", data.gamma_dot);
                      if (form == YieldForm::exponential)
                        check_scale(last, "p_0", data.p);
                    }
                  catch (const NotIdentifiable &ni)
                    {
                      why             = ni.what();
                      entry["status"] = std::string("not identifiable: ") +
                                        why + " (" + e.what() + ")";
                    }
                }
              failures.push_back(why);
            }
          best.yield_forms.push_back(entry);
        }
      if (best.status.empty())
        {
          // Prefer a failure that names its parameter ("NAME: why").
          best.status = failures.empty() ? "failed" : failures.front();
          for (const auto &f : failures)
            if (f.find(':') != std::string::npos &&
                f.substr(0, f.find(':')).find(' ') == std::string::npos)
              {
                best.status = f;
                break;
              }
          return best;
        }
      return best;
    }

    // The flowing bins: those whose strain rate is at least FRACTION of the
    // band's (the 95th percentile of the selected bins' strain rates) and above
    // rest.
    struct FlowingBins
    {
      std::vector<std::size_t> index;
      double                   threshold = 0, band = 0, fraction = 0;
      json
      to_json(const std::string &note) const
      {
        return {{"count", index.size()},
                {"strain_rate_min", threshold},
                {"band_strain_rate", band},
                {"fraction", fraction},
                {"note", note}};
      }
      std::string
      shortfall(std::size_t total, std::size_t needed) const
      {
        std::ostringstream m;
        m << "only " << index.size() << " of " << total
          << " bins flow (strain rate > " << threshold << " 1/s = " << fraction
          << " x the band's " << band << " 1/s, and above rest): at least "
          << needed << " are needed";
        return m.str();
      }
    };

    FlowingBins
    flowing_bins(const FitData &data, double fraction, double rest)
    {
      FlowingBins         f;
      std::vector<double> rates = data.gamma_dot;
      std::sort(rates.begin(), rates.end());
      f.band =
        rates.empty() ?
          0 :
          rates[std::min(rates.size() - 1, std::size_t(0.95 * rates.size()))];
      f.fraction  = fraction;
      f.threshold = std::max(fraction * f.band, rest);
      for (std::size_t i = 0; i < data.gamma_dot.size(); ++i)
        if (data.gamma_dot[i] > f.threshold)
          f.index.push_back(i);
      return f;
    }

    // rate_independent: mu = mu_max(p) is the stress ratio of flowing material
    // (the yield value), not the mean over bins that creep below it; it is
    // fitted to the flowing bins.
    Candidate
    fit_rate_independent(const FitData             &data,
                         const std::vector<double> &y,
                         const std::vector<double> &w,
                         int                        folds,
                         double                     fraction,
                         double                     rest)
    {
      const FlowingBins flowing = flowing_bins(data, fraction, rest);
      const std::size_t needed = 6; // the 3 parameters of the exponential form,
                                    // with 3 degrees of freedom to spare
      if (flowing.index.size() < needed)
        {
          Candidate c;
          c.model  = "rate_independent";
          c.status = "mu_max: " + flowing.shortfall(data.size(), needed) +
                     " for the yield value";
          return c;
        }
      Candidate c =
        fit_with_forms("rate_independent", data, y, w, folds, flowing.index);
      c.extra["flowing_bins"] = flowing.to_json(
        "mu_max(p) is fitted to these bins only (the yield value); cv_rmse is "
        "over all selected bins");
      return c;
    }

    // nonlocal_fluidity (Henann & Kamrin 2013): mu_s, b and A together from the
    // fluidity equation at the stencil bins (calibration/fluidity.h), started
    // from the exact linear solution on a grid of mu_s. The local limit mu =
    // mu_s + b I on the flowing bins is fitted too and reported
    // ("local_limit"), but it is not the law: in a quasi-static cell the flow
    // is dominated by the nonlocal term and the local limit misreads mu_s and b
    // (calibration/README.md).
    Candidate
    fit_nonlocal(const FieldsData          &fields,
                 const Selection           &sel,
                 const FitData             &data,
                 const std::vector<double> &mu,
                 const std::vector<double> &w,
                 int                        folds,
                 double                     fraction,
                 double                     rest,
                 std::size_t                min_stencil)
    {
      Candidate c;
      c.model = "nonlocal_fluidity";
      c.weights =
        "equal (the fluidity equation per unit g; scale from the residuals)";
      const FlowingBins flowing = flowing_bins(data, fraction, rest);
      json              local   = {
                       {"law", "mu = mu_s + b I (A -> 0), fitted to the flowing bins"},
                       {"flowing_bins",
                        flowing.to_json("the local limit is fitted to these bins")}};
      try
        {
          if (flowing.index.size() < 3)
            throw NotIdentifiable("b", flowing.shortfall(data.size(), 3));
          const ModelSpec spec = local_limit_model(data);
          const FitResult r =
            fit_least_squares(spec.problem(mu, w), {}, flowing.index);
          local["parameters"]  = parameters_json(r);
          local["uncertainty"] = uncertainty_json(r);
          local["fit"]         = {{"rmse", number(r.rmse)},
                                  {"aic", number(r.aic)},
                                  {"n_points", r.n}};
          local["status"]      = "ok";
        }
      catch (const std::exception &e)
        {
          local["status"] = std::string("not fitted: ") + e.what();
        }
      c.extra["local_limit"] = local;

      const FluidityStencil stencil = fluidity_stencil(fields, sel, rest);
      try
        {
          const FluidityData &d = stencil.data;
          if (d.size() < min_stencil)
            {
              std::ostringstream m;
              m << "only " << d.size() << " of the " << stencil.candidates
                << " flowing selected bins have their four "
                << "neighbours selected and flowing (the finite-difference Laplacian of g needs them): at least "
                << min_stencil << " are needed";
              throw NotIdentifiable("A", m.str());
            }
          // x = d^2 lap g / g, the coefficient of A^2: no curvature, or no
          // spread of it, leaves A free.
          double sx = 0, sxx = 0;
          for (std::size_t i = 0; i < d.size(); ++i)
            {
              const double x = d.d * d.d * d.laplacian[i] / d.g[i];
              sx += x, sxx += x * x;
            }
          const double rms = std::sqrt(sxx / d.size()),
                       spread =
                         std::sqrt(std::max(0.0,
                                            sxx / d.size() -
                                              sx * sx / (d.size() * d.size())));
          if (!(rms > 1e-12) || !(spread > 1e-6 * rms))
            {
              std::ostringstream m;
              m << "d^2 lap g / g at the " << d.size()
                << " stencil bins has rms " << rms << " and spread " << spread
                << ": g = gamma_dot / mu shows no curvature to set the cooperativity length xi = A d / sqrt|mu - mu_s|";
              throw NotIdentifiable("A", m.str());
            }
          const ModelSpec spec  = fluidity_model(d);
          c.fit                 = fit_spec(spec,
                           std::vector<double>(d.size(), 0.0),
                           std::vector<double>(d.size(), 1.0),
                           folds,
                           true);
          c.law                 = spec.to_law(c.fit.theta);
          const std::string bad = law_check(c.law);
          if (!bad.empty())
            throw NotIdentifiable("A", "the fitted law is not valid: " + bad);
        }
      catch (const NotIdentifiable &e)
        {
          c.status = e.what();
        }
      catch (const FitFailed &e)
        {
          c.status = std::string("A: ") + e.what();
        }
      c.extra["fluidity_equation"] = {
        {"residual",
         "|mu - mu_s| (1 - g_loc / g) - A^2 d^2 lap g / g at each stencil bin (the equation xi^2 lap g "
         "= g - g_loc times |mu - mu_s| / g), equal weights; rmse, aic and cv_rmse are of this residual"},
        {"stencil_bins", stencil.data.size()},
        {"flowing_selected_bins", stencil.candidates},
        {"laplacian",
         "finite differences on the bin grid, axisymmetric (1/r) d/dr (r dg/dr) + d2g/dz2; only bins "
         "whose four neighbours are selected"},
        {"cv_comparable", false},
        {"note",
         "the residual is in the fluidity equation, not in mu: cv_rmse does not compare with the mu "
         "families', so nonlocal_fluidity is not chosen by the held-out error (only by --model)"}};
      return c;
    }

    Candidate
    fit_family(const std::string         &model,
               const FitData             &data,
               const std::vector<double> &y,
               const std::vector<double> &w,
               int                        folds)
    {
      if (model == "stretched_exponential")
        return fit_with_forms(model, data, y, w, folds);
      Candidate c;
      c.model = model;
      const ModelSpec spec =
        model == "mu_of_I" ? mu_of_I_model(data) : power_law_model(data);
      try
        {
          c.fit                 = fit_spec(spec, y, w, folds, true);
          c.law                 = spec.to_law(c.fit.theta);
          const std::string bad = law_check(c.law);
          if (!bad.empty())
            throw NotIdentifiable(c.fit.names[0],
                                  "the fitted law is not valid: " + bad);
          if (model == "mu_of_I")
            check_scale(c.fit, "I_0", data.I);
          if (model == "power_law")
            c.extra["gamma_dot_ref"] = {
              {"value", std::get<law::PowerLaw>(c.law).gamma_dot_ref},
              {"note", "fixed at the geometric mean strain rate of the bins"}};
        }
      catch (const NotIdentifiable &e)
        {
          c.status = e.what();
        }
      catch (const FitFailed &e)
        {
          c.status = e.what();
        }
      return c;
    }

    json
    fit_json(const FitResult &r, const std::string &weights)
    {
      return {{"rmse", number(r.rmse)},
              {"aic", number(r.aic)},
              {"cv_rmse", number(r.cv_rmse)},
              {"n_points", r.n},
              {"iterations", r.iterations},
              {"residual_scale", number(std::sqrt(r.s2))},
              {"weights", weights},
              {"interval_method", r.interval_method},
              {"correlation", correlation_json(r)}};
    }

    json
    candidate_json(const Candidate &c, const std::string &weights)
    {
      json j = {{"model", c.model}, {"status", c.status}};
      if (!c.form.empty() || !c.yield_forms.empty())
        j["mu_max_form"] = c.form;
      if (!c.yield_forms.empty())
        j["yield_forms"] = c.yield_forms;
      for (const auto &[k, v] : c.extra.items())
        j[k] = v; // also when not fitted (the local limit, the stencil)
      if (!c.ok())
        return j;
      j["parameters"]  = law::parameters_to_json(c.law);
      j["uncertainty"] = uncertainty_json(c.fit);
      j["fit"] = fit_json(c.fit, c.weights.empty() ? weights : c.weights);
      return j;
    }

    // A quantile fit over the yield forms: the best by the check-loss AIC,
    // bootstrapped.
    struct Envelope
    {
      FitResult   fit;
      std::string form;
      json        forms = json::array();
      ModelSpec   spec;
    };

    Envelope
    upper_envelope(const FitData             &data,
                   const std::vector<double> &y,
                   double                     tau,
                   int                        bootstrap)
    {
      Envelope        best;
      QuantileOptions q;
      q.bootstrap = 0;
      bool have   = false;
      for (YieldForm form : forms)
        {
          const ModelSpec spec =
            yield_surface_model(data, form, "yield_surface");
          json entry = {{"form", form_name(form)}};
          try
            {
              const FitResult r = fit_quantile(
                spec.problem(y, std::vector<double>(y.size(), 1.0)), tau, q);
              check_yield_surface(spec, r);
              if (form == YieldForm::exponential)
                check_scale(r, "p_0", data.p);
              entry["status"]         = "ok";
              entry["aic"]            = r.aic;
              entry["check_loss"]     = r.check_loss;
              entry["fraction_above"] = 1 - r.fraction_below;
              try
                {
                  entry["cv_check_loss"] = cross_validated_check_loss(
                    spec.problem(y, std::vector<double>(y.size(), 1.0)),
                    tau,
                    5);
                }
              catch (const std::exception &e)
                {
                  entry["cv_check_loss"] = nullptr;
                }
              entry["parameters"] = parameters_json(r);
              if (!have || r.aic < best.fit.aic)
                best.fit = r, best.form = form_name(form), best.spec = spec,
                have = true;
            }
          catch (const FitFailed &e)
            {
              entry["status"] = std::string("failed: ") + e.what();
              if (form == YieldForm::exponential && e.last().size() == 3)
                {
                  FitResult last;
                  last.names = spec.names;
                  last.theta = e.last();
                  try
                    {
                      check_scale(last, "p_0", data.p);
                    }
                  catch (const NotIdentifiable &ni)
                    {
                      entry["status"] = std::string("not identifiable: ") +
                                        ni.what() + " (" + e.what() + ")";
                    }
                }
            }
          catch (const std::exception &e)
            {
              entry["status"] = std::string("failed: ") + e.what();
            }
          best.forms.push_back(entry);
        }
      if (!have)
        throw FitFailed(
          "upper envelope: no yield-surface form could be fitted");
      q.bootstrap = bootstrap;
      best.fit =
        fit_quantile(best.spec.problem(y, std::vector<double>(y.size(), 1.0)),
                     tau,
                     q);
      return best;
    }

    std::vector<double>
    evaluate_spec(const ModelSpec       &spec,
                  const Eigen::VectorXd &theta,
                  std::size_t            n)
    {
      std::vector<std::size_t> idx(n);
      for (std::size_t i = 0; i < n; ++i)
        idx[i] = i;
      Eigen::VectorXd f(n);
      Eigen::MatrixXd J(n, theta.size());
      spec.f(theta, idx, f, J);
      return std::vector<double>(f.data(), f.data() + n);
    }

    json
    interval_json(double value, double lo, double hi)
    {
      return {{"value", number(value)}, {"ci95", {number(lo), number(hi)}}};
    }

  } // namespace

  namespace
  {
    // The DEM's time windows (/windows, per bin) reduced to one series: the
    // mean over the band bins (0.2 < omega/Omega < 0.8 in the whole-interval
    // fields, two diameters from the walls, below H - 2 d) of the anisotropy
    // and the strain rate per window, the anisotropy's standard error from the
    // spread over those bins.
    TransientInput
    transient_from_windows(const FieldsData &d, const std::string &path)
    {
      TransientInput    in;
      const std::size_t nw = d.window_time.size(), nb = d.r.size() * d.z.size();
      for (const char *name : {"anisotropy", "strain_rate"})
        if (!d.windows.count(name))
          throw InputError(path, std::string("/windows/") + name, "missing");
      if (!d.fields.count("omega_over_Omega"))
        throw InputError(path, "/fields/omega_over_Omega", "missing");
      const auto              &wa    = d.windows.at("anisotropy");
      const auto              &wg    = d.windows.at("strain_rate");
      const auto              &ratio = d.fields.at("omega_over_Omega");
      std::vector<std::size_t> band;
      for (std::size_t iz = 0; iz < d.z.size(); ++iz)
        for (std::size_t ir = 0; ir < d.r.size(); ++ir)
          {
            const std::size_t b = iz * d.r.size() + ir;
            if (!(ratio[b] > 0.2 && ratio[b] < 0.8))
              continue;
            if (d.r[ir] < d.R_i + 2 * d.d_mean ||
                d.r[ir] > d.R_o - 2 * d.d_mean || d.z[iz] > d.H - 2 * d.d_mean)
              continue;
            band.push_back(b);
          }
      if (band.size() < 3)
        {
          in.status =
            "the /windows have fewer than 3 band bins (0.2 < omega/Omega < 0.8); beta is not calibrated";
          return in;
        }
      for (std::size_t w = 0; w < nw; ++w)
        {
          double sa = 0, sa2 = 0, sg = 0;
          int    n = 0;
          for (std::size_t b : band)
            {
              const double a = wa[w * nb + b], g = wg[w * nb + b];
              if (!std::isfinite(a) || !std::isfinite(g))
                continue;
              sa += a;
              sa2 += a * a;
              sg += g;
              ++n;
            }
          if (n < 3)
            continue;
          const double mean = sa / n,
                       var  = std::max(0.0, (sa2 - n * mean * mean) / (n - 1));
          in.data.t.push_back(d.window_time[w]);
          in.data.gamma_dot.push_back(sg / n);
          in.data.a.push_back(mean);
          in.data.a_stderr.push_back(std::max(1e-6, std::sqrt(var / n)));
        }
      try
        {
          in.data.check();
        }
      catch (const std::invalid_argument &e)
        {
          throw InputError(path, "/windows", e.what());
        }
      in.present = in.data.size() >= 4;
      in.status  = in.present ?
                     "ok: " + std::to_string(in.data.size()) +
                      " windows of the DEM (/windows), mean over " +
                      std::to_string(band.size()) + " band bins" :
                     "fewer than 4 usable /windows; beta is not calibrated";
      return in;
    }
  } // namespace

  TransientInput
  read_transient(const std::string &path)
  {
    TransientInput in;
    Hdf5File       f(path, Hdf5File::Mode::read);
    if (!f.exists("/transient") && f.exists("/windows/time"))
      return transient_from_windows(read_fields(path), path);
    if (!f.exists("/transient"))
      {
        in.status =
          "missing: the fields file has neither /windows (averaging/window interval > 0 in the DEM scene) nor "
          "/transient (/transient/time, /transient/strain_rate, /transient/anisotropy), so beta is not calibrated";
        return in;
      }
    auto read = [&](const char *name) {
      const std::string p = std::string("/transient/") + name;
      if (!f.exists(p))
        return std::vector<double>{};
      return f.read_double(p);
    };
    const auto a = read("anisotropy"), se = read("anisotropy_stderr");
    if (a.empty())
      throw InputError(path,
                       "/transient/anisotropy",
                       "missing (the windows' mean anisotropy)");
    const auto strain = read("strain");
    if (!strain.empty())
      {
        in.data = TransientData::from_strain(strain, a, se);
      }
    else
      {
        in.data.t         = read("time");
        in.data.gamma_dot = read("strain_rate");
        in.data.a         = a;
        in.data.a_stderr  = se;
        if (in.data.t.empty() || in.data.gamma_dot.empty())
          throw InputError(
            path,
            "/transient/time",
            "the windows need /transient/strain, or /transient/time and "
            "/transient/strain_rate");
      }
    try
      {
        in.data.check();
      }
    catch (const std::invalid_argument &e)
      {
        throw InputError(path, "/transient", e.what());
      }
    in.present = true;
    in.status  = "ok: " + std::to_string(in.data.size()) + " windows";
    return in;
  }

  json
  calibrate(const FieldsData         &fields,
            const TransientInput     &transient,
            const CalibrationOptions &o,
            const std::string        &file,
            std::ostream             &log)
  {
    if (!o.model.empty())
      law::check_family(o.model, file, "--model");

    // 1. Selection and identifiability.
    const Selection sel = select_bins(fields, o.selection, file);
    log << "shearband calibrate: " << sel.report() << "\n";
    const std::size_t n = sel.bins.size();
    const std::string first_parameter =
      o.model == "mu_of_I" || o.model == "nonlocal_fluidity" ? "mu_s" :
      o.model == "power_law"                                 ? "mu_ref" :
                                                               "mu_max";
    if (n < o.min_bins)
      throw InputError(file,
                       "parameters/" + first_parameter,
                       "too few bins: " + sel.report() + "; at least " +
                         std::to_string(o.min_bins) +
                         " are needed to fit a law");
    const bool   rate_models = o.model != "rate_independent";
    const double rest        = std::isnan(o.rest_strain_rate) ?
                                 1e-6 * std::abs(fields.Omega) :
                                 o.rest_strain_rate;
    double       gmin = INFINITY, gmax = 0;
    std::size_t  moving = 0;
    for (const auto &b : sel.bins)
      if (b.gamma_dot > rest)
        ++moving, gmin = std::min(gmin, b.gamma_dot),
                  gmax = std::max(gmax, b.gamma_dot);
    if (rate_models && moving == 0)
      {
        std::ostringstream s;
        s << "all " << n
          << " selected bins are at rest (strain_rate <= " << rest
          << " 1/s): the rate dependence (gamma_dot_0, alpha; I_0; n) cannot be identified";
        throw InputError(file, "parameters/gamma_dot_0", s.str());
      }
    if (rate_models && gmax - gmin <= 1e-6 * gmax)
      {
        std::ostringstream s;
        s << "all " << moving << " moving bins have one strain rate (" << gmax
          << " 1/s): the rate exponent cannot be identified";
        throw InputError(file, "parameters/alpha", s.str());
      }

    FitData data;
    data.d     = fields.d_mean;
    data.rho_p = fields.rho_p;
    std::vector<double> mu, a, w;
    for (const auto &b : sel.bins)
      {
        data.gamma_dot.push_back(b.gamma_dot);
        data.p.push_back(b.p);
        data.I.push_back(b.I);
        mu.push_back(b.mu);
        a.push_back(b.a);
        w.push_back(sel.mu_stderr ? 1 / (b.mu_stderr * b.mu_stderr) : 1.0);
      }
    const std::string weights =
      sel.mu_stderr ?
        "1/mu_stderr^2 (relative; scale from the residuals)" :
        "equal (no mu_stderr in the file; scale from the residuals)";

    // 2. The law families.
    std::vector<Candidate> candidates;
    const bool             rate_data = moving > 0 && gmax - gmin > 1e-6 * gmax;
    for (const auto &model : families)
      {
        if (!rate_data && model != "rate_independent")
          {
            Candidate c;
            c.model  = model;
            c.status = "not fitted: the bins have no range of strain rates";
            candidates.push_back(c);
            continue;
          }
        if (model == "mu_of_I" && !(fields.rho_p > 0))
          {
            Candidate c;
            c.model = model;
            c.status =
              "rho_p: the fields file has no particle density (rho_p > 0), so I is unknown";
            candidates.push_back(c);
            continue;
          }
        candidates.push_back(
          model == "rate_independent" ?
            fit_rate_independent(
              data, mu, w, o.folds, o.flowing_fraction, rest) :
            fit_family(model, data, mu, w, o.folds));
        const Candidate &c = candidates.back();
        if (c.ok())
          log << "shearband calibrate: " << c.model
              << (c.form.empty() ? "" : " (mu_max " + c.form + ")") << ": rmse "
              << c.fit.rmse << ", cv_rmse " << c.fit.cv_rmse << ", aic "
              << c.fit.aic << ", " << c.fit.iterations << " iterations\n";
        else
          log << "shearband calibrate: " << c.model
              << ": not fitted: " << c.status << "\n";
      }
    {
      Candidate c;
      c.model = "nonlocal_fluidity";
      if (!rate_data)
        c.status = "not fitted: the bins have no range of strain rates";
      else if (!(fields.rho_p > 0))
        c.status =
          "rho_p: the fields file has no particle density (rho_p > 0), so g_loc is unknown";
      else
        c = fit_nonlocal(fields,
                         sel,
                         data,
                         mu,
                         w,
                         o.folds,
                         o.flowing_fraction,
                         rest,
                         o.min_stencil_bins);
      if (c.ok())
        log << "shearband calibrate: nonlocal_fluidity: mu_s " << c.fit.theta[0]
            << ", b " << c.fit.theta[1] << ", A " << c.fit.theta[2] << " from "
            << c.fit.n << " stencil bins (fluidity-equation rmse " << c.fit.rmse
            << ", cv_rmse " << c.fit.cv_rmse
            << ", not comparable with the mu families')\n";
      else
        log << "shearband calibrate: nonlocal_fluidity: not fitted: "
            << c.status << "\n";
      candidates.push_back(c);
    }
    const Candidate *chosen = nullptr;
    std::string      best_by_cv, best_by_aic;
    double           best_cv = INFINITY, best_aic = INFINITY;
    for (const auto &c : candidates)
      {
        if (c.model == "nonlocal_fluidity")
          continue; // its residual is not in mu (fit.cv_comparable)
        if (c.ok() && c.fit.cv_rmse < best_cv)
          best_cv = c.fit.cv_rmse, best_by_cv = c.model;
        if (c.ok() && c.fit.aic < best_aic)
          best_aic = c.fit.aic, best_by_aic = c.model;
      }
    // No candidate could be cross-validated: the lowest AIC decides (and says
    // so).
    const bool        by_aic = best_by_cv.empty() && !best_by_aic.empty();
    const std::string wanted = !o.model.empty() ? o.model :
                               by_aic           ? best_by_aic :
                                                  best_by_cv;
    for (const auto &c : candidates)
      if (c.model == wanted)
        chosen = &c;
    if (!chosen || !chosen->ok())
      {
        // The model asked for (or every model) cannot be fitted: name its first
        // parameter.
        const Candidate  &c     = chosen ? *chosen : candidates.front();
        const auto        colon = c.status.find(':');
        const std::string parameter =
          colon == std::string::npos ? "" : c.status.substr(0, colon);
        throw InputError(
          file,
          "parameters/" +
            (parameter.empty() || parameter.find(' ') != std::string::npos ?
               first_parameter :
               parameter),
          c.model + " cannot be fitted to these bins: " + c.status);
      }

    // 3. Claims (DESIGN.md §4).
    json           claims = json::object();
    const Envelope a_env  = upper_envelope(data, a, o.tau_upper, o.bootstrap);
    {
      json   j          = {{"quantity", "anisotropy a = sigma_D / p against p"},
                           {"method",
                            "quantile regression (IRLS on the check loss), tau = " +
                              std::to_string(o.tau_upper) +
                              "; forms by the asymmetric-Laplace AIC"},
                           {"forms", a_env.forms},
                           {"chosen", a_env.form},
                           {"nonlinear", a_env.form == "exponential"},
                           {"parameters", parameters_json(a_env.fit)},
                           {"uncertainty", uncertainty_json(a_env.fit)},
                           {"interval_method", a_env.fit.interval_method}};
      double aic_linear = NAN, aic_exp = NAN;
      for (const auto &f : a_env.forms)
        {
          if (!f.contains("aic"))
            continue;
          if (f["form"] == "linear")
            aic_linear = f["aic"].get<double>();
          if (f["form"] == "exponential")
            aic_exp = f["aic"].get<double>();
        }
      j["aic_linear_minus_exponential"] = number(aic_linear - aic_exp);
      claims["1_yield_surface"]         = j;
    }
    const std::vector<double> a_max_at =
      evaluate_spec(a_env.spec, a_env.fit.theta, n);
    {
      // mu_macro(p): the upper envelope of mu against p.
      const Envelope mu_env = upper_envelope(data, mu, o.tau_upper, 0);
      const std::vector<double> mu_macro =
        evaluate_spec(mu_env.spec, mu_env.fit.theta, n);
      std::size_t above = 0;
      for (std::size_t i = 0; i < n; ++i)
        above += a[i] > mu_macro[i];
      claims["2_anisotropy_below_mu_macro"] = {
        {"mu_macro",
         "the upper envelope (quantile tau = " + std::to_string(o.tau_upper) +
           ") of mu = |tau| / p against p, form " + mu_env.form},
        {"mu_macro_parameters", parameters_json(mu_env.fit)},
        {"bins_above", above},
        {"n", n},
        {"fraction_above", double(above) / n},
        {"reference_fraction_of_mu_above", 1 - mu_env.fit.fraction_below}};
    }
    const Candidate *stretched = nullptr;
    for (const auto &c : candidates)
      if (c.model == "stretched_exponential" && c.ok())
        stretched = &c;
    double lb_gamma_dot_0 = NAN, lb_lo = NAN, lb_hi = NAN;
    {
      const ModelSpec lb = lower_bound_model(data);
      QuantileOptions q;
      q.bootstrap = o.bootstrap;
      json j      = {{"quantity", "anisotropy a against gamma_dot"},
                     {"form",
                      "a_lb = a_max [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)]"},
                     {"method",
                      "quantile regression (IRLS on the check loss), tau = " +
                        std::to_string(o.tau_lower)}};
      if (rate_data)
        {
          try
            {
              const FitResult r =
                fit_quantile(lb.problem(a, std::vector<double>(n, 1.0)),
                             o.tau_lower,
                             q);
              check_scale(r, "gamma_dot_0", data.gamma_dot);
              j["parameters"]      = parameters_json(r);
              j["uncertainty"]     = uncertainty_json(r);
              j["interval_method"] = r.interval_method;
              j["fraction_below"]  = r.fraction_below;
              j["alpha_below_1"]   = r.upper[2] < 1;
              double mean_amax     = 0;
              for (double v : a_max_at)
                mean_amax += v / n;
              j["a_max_over_mean_yield_surface"] = r.theta[0] / mean_amax;
              lb_gamma_dot_0 = r.theta[1], lb_lo = r.lower[1],
              lb_hi = r.upper[1];
            }
          catch (const std::exception &e)
            {
              j["status"] = std::string("not fitted: ") + e.what();
            }
        }
      else
        {
          j["status"] = "not fitted: the bins have no range of strain rates";
        }
      if (stretched)
        {
          const auto       &f = stretched->fit;
          const std::size_t k = f.names.size();
          j["mu_law"]         = {
                    {"gamma_dot_0",
                     interval_json(f.theta[k - 2], f.lower[k - 2], f.upper[k - 2])},
                    {"alpha",
                     interval_json(f.theta[k - 1], f.lower[k - 1], f.upper[k - 1])},
                    {"alpha_below_1", f.upper[k - 1] < 1}};
        }
      claims["3_lower_envelope"] = j;
    }
    {
      const double T = o.shearing_time;
      json         j = {
                {"definition",
                 "s_0 / d = gamma_dot_0 T: the relative displacement, in particle diameters, of two layers one "
                         "diameter apart sheared at the rate gamma_dot_0 for the time T since the shear started (T = the "
                         "end of the averaging window); from the evolution law: s_0 / d = 1 / beta"},
                {"T", number(T)}};
      if (std::isfinite(T))
        {
          j["from_lower_envelope"] =
            interval_json(lb_gamma_dot_0 * T, lb_lo * T, lb_hi * T);
          if (stretched)
            {
              const auto       &f = stretched->fit;
              const std::size_t k = f.names.size();
              j["from_mu_law"]    = interval_json(f.theta[k - 2] * T,
                                               f.lower[k - 2] * T,
                                               f.upper[k - 2] * T);
            }
        }
      else
        {
          j["status"] =
            "T unknown: the fields file has no averaging_end_time and no scene end time was given";
        }
      claims["4_shear_path"] = j;
    }
    double beta             = 0;
    bool   evolution_fitted = false;
    {
      json j = {
        {"law", "da/dgamma = beta (a_ss - a), dgamma = gamma_dot dt"},
        {"method",
         "CVODES (BDF, rtol 1e-10) with forward sensitivities; Gauss-Newton"},
        {"status", transient.status}};
      if (transient.present)
        {
          // The series the law is fitted to, for the report's figure of the
          // transient.
          const TransientData &data = transient.data;
          j["data"]                 = {{"time", data.t},
                                       {"strain_rate", data.gamma_dot},
                                       {"strain", data.accumulated_strain()},
                                       {"anisotropy", data.a},
                                       {"anisotropy_stderr", data.a_stderr}};
          try
            {
              const FitResult r = fit_evolution(transient.data);
              j["parameters"]   = parameters_json(r);
              j["uncertainty"]  = uncertainty_json(r);
              j["fit"]          = fit_json(r,
                                  transient.data.a_stderr.empty() ?
                                             "equal" :
                                             "1/anisotropy_stderr^2");
              j["shear_path_d"] =
                interval_json(1 / r.theta[0],
                              1 / r.upper[0],
                              r.lower[0] > 0 ? 1 / r.lower[0] : NAN);
              beta                                     = r.theta[0];
              claims["4_shear_path"]["from_evolution"] = j["shear_path_d"];
              log << "shearband calibrate: evolution law: beta " << r.theta[0]
                  << " +- " << r.stderr_[0] << " from " << r.n << " windows, "
                  << r.iterations << " Gauss-Newton iterations\n";
              evolution_fitted = true;
            }
          catch (const NotIdentifiable &e)
            {
              // The steady law stands without it: record why beta is not known.
              j["status"] = "not identifiable: parameters/" + e.parameter() +
                            ": " + e.why();
              log << "shearband calibrate: evolution law: "
                  << j["status"].get<std::string>() << "\n";
            }
          catch (const std::exception &e)
            {
              // E.g. CVODES failing on a beta that runs away when the windows
              // show no transient.
              j["status"] =
                std::string(
                  "not identifiable: parameters/beta: the fit failed (") +
                e.what() +
                "); the windows may show no transient (the start-up is shorter than one window)";
              log << "shearband calibrate: evolution law: "
                  << j["status"].get<std::string>() << "\n";
            }
        }
      else
        {
          log << "shearband calibrate: evolution law: " << transient.status
              << "\n";
        }
      claims["5_evolution"] = j;
    }
    {
      std::vector<double> rz, tau;
      for (const auto &b : sel.bins)
        if (std::isfinite(b.sigma_rz) && std::isfinite(b.tau))
          rz.push_back(std::abs(b.sigma_rz)), tau.push_back(b.tau);
      json j = {
        {"definition",
         "median |sigma_rz| / median sqrt(sigma_rphi^2 + sigma_phiz^2) over the selected bins"}};
      if (!rz.empty())
        j["ratio"] = number(median(rz) / median(tau)), j["n"] = rz.size();
      else
        j["status"] = "the fields file has no sigma_rz, sigma_rphi, sigma_phiz";
      claims["6_sigma_rz"] = j;
    }

    // 4. The document.
    law::Law law = chosen->law;
    if (auto *s = std::get_if<law::StretchedExponential>(&law))
      s->beta = beta;
    json parameters = law::parameters_to_json(law);
    parameters["d"] = fields.d_mean;
    if (fields.rho_p > 0)
      parameters["rho_p"] = fields.rho_p;
    json uncertainty = uncertainty_json(chosen->fit);
    if (chosen->model == "stretched_exponential")
      {
        if (evolution_fitted)
          uncertainty["beta"] = claims["5_evolution"]["uncertainty"]["beta"];
        else
          uncertainty["beta"] = {
            {"status",
             "not calibrated (beta = 0): " +
               claims["5_evolution"]["status"].get<std::string>()}};
      }
    json cands = json::array();
    for (const auto &c : candidates)
      cands.push_back(candidate_json(c, weights));
    json selection = {{"used", n},
                      {"total", sel.total},
                      {"rejected", sel.rejected},
                      {"wall_distance_d", o.selection.wall_distance},
                      {"surface_distance_d", o.selection.surface_distance},
                      {"min_samples", o.selection.min_samples},
                      {"pressure_floor_Pa", sel.pressure_floor},
                      {"rest_strain_rate", rest},
                      {"weights", weights}};
    json fit       = fit_json(chosen->fit,
                        chosen->weights.empty() ? weights : chosen->weights);
    fit["selected_by"] =
      !o.model.empty() ? "--model" :
      by_aic           ? "lowest aic (no candidate could be cross-validated)" :
                         "lowest cv_rmse (" + std::to_string(o.folds) + "-fold)";
    fit["best_by_cv"] = best_by_cv;
    for (const auto &[k, v] : chosen->extra.items())
      fit[k] = v; // fixed parameters, the flowing bins
    log << "shearband calibrate: model " << chosen->model << " ("
        << fit["selected_by"].get<std::string>() << "), fitted to "
        << chosen->fit.n << " of " << n << " selected bins\n";
    return {{"model", chosen->model},
            {"references", law::model_references(chosen->model)},
            {"parameters", parameters},
            {"uncertainty", uncertainty},
            {"fit", fit},
            {"candidates", cands},
            {"claims", claims},
            {"source",
             {{"program", o.program},
              {"fields", file},
              {"fields_source", fields.source},
              {"geometry", fields.geometry},
              {"coordinates", fields.coordinates},
              {"selection", selection}}}};
  }

  CalibrationInput
  read_calibration_input(const std::string        &fields_path,
                         const CalibrationOptions &options)
  {
    CalibrationInput in{read_fields(fields_path),
                        read_transient(fields_path),
                        options};
    Hdf5File         f(fields_path, Hdf5File::Mode::read);
    if (f.has_attribute("averaging_end_time"))
      in.options.shearing_time = f.read_attribute_double("averaging_end_time");
    return in;
  }

  json
  calibrate_file(const std::string        &fields_path,
                 const std::string        &law_path,
                 const CalibrationOptions &options,
                 std::ostream             &log)
  {
    const CalibrationInput in = read_calibration_input(fields_path, options);
    const json             document =
      calibrate(in.fields, in.transient, in.options, fields_path, log);
    write_json_file(law_path, document);
    log << "shearband calibrate: wrote " << law_path << "\n";
    return document;
  }

} // namespace shearband::calibration
