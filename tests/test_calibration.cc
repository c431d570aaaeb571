// The calibration (issue #4): least squares, quantile regression, the CVODES
// evolution law, and fields.h5 -> law.json on synthetic fields files from known
// laws.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "app/cli.h"
#include "calibration/calibrate.h"
#include "calibration/evolution.h"
#include "calibration/fit_models.h"
#include "calibration/fluidity.h"
#include "calibration/least_squares.h"
#include "calibration/synthetic.h"
#include "common/errors.h"
#include "common/hdf5_file.h"

using namespace shearband;
using namespace shearband::calibration;
namespace fs = std::filesystem;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace
{

  struct TempDir
  {
    fs::path path;
    TempDir()
    {
      std::string tmpl =
        (fs::temp_directory_path() / "shearband-calibration-XXXXXX").string();
      REQUIRE(mkdtemp(tmpl.data()) != nullptr);
      path = tmpl;
    }
    ~TempDir()
    {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
    std::string
    operator/(const std::string &name) const
    {
      return (path / name).string();
    }
  };

  struct CliResult
  {
    int         status;
    std::string out, err;
  };
  CliResult
  run_cli(const std::vector<std::string> &args)
  {
    std::ostringstream out, err;
    const int          status = cli::run(args, out, err);
    return {status, out.str(), err.str()};
  }

  bool
  contains(const std::string &s, const std::string &part)
  {
    return s.find(part) != std::string::npos;
  }

  nlohmann::json
  read_json(const std::string &path)
  {
    std::ifstream  in(path);
    nlohmann::json j;
    in >> j;
    return j;
  }

  // Central finite differences of a model's Jacobian.
  void
  check_jacobian(const ModelSpec &spec, const VectorXd &theta, std::size_t n)
  {
    std::vector<std::size_t> idx(n);
    for (std::size_t i = 0; i < n; ++i)
      idx[i] = i;
    VectorXd f(n), fp(n), fm(n);
    MatrixXd J(n, theta.size()), Jd(n, theta.size());
    spec.f(theta, idx, f, J);
    for (Eigen::Index j = 0; j < theta.size(); ++j)
      {
        const double h  = 1e-6 * std::max(std::abs(theta[j]), 1e-3);
        VectorXd     tp = theta, tm = theta;
        tp[j] += h;
        tm[j] -= h;
        spec.f(tp, idx, fp, Jd);
        spec.f(tm, idx, fm, Jd);
        const VectorXd fd = (fp - fm) / (2 * h);
        INFO(spec.model << " " << spec.form << " d/d " << spec.names[j]);
        CHECK((fd - J.col(j)).cwiseAbs().maxCoeff() <=
              1e-6 * (J.col(j).cwiseAbs().maxCoeff() + 1e-12));
      }
    // The values are the laws' own.
    const law::Law l = spec.to_law(theta);
    (void)l;
  }

} // namespace

TEST_CASE("calibration: least squares, quantile regression, identifiability",
          "[calibration]")
{
  SECTION("Student t quantiles")
  {
    CHECK(student_t_quantile(0.975, 1) == Approx(12.706204736).epsilon(1e-8));
    CHECK(student_t_quantile(0.975, 10) == Approx(2.228138852).epsilon(1e-8));
    CHECK(student_t_quantile(0.975, 1000) == Approx(1.962339081).epsilon(1e-8));
    CHECK(student_t_quantile(0.025, 5) == Approx(-2.570581836).epsilon(1e-8));
  }
  // y = 2 + 3 x + noise, weighted: LM must land on the normal-equation
  // solution.
  std::mt19937_64                  rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  const std::size_t                n = 200;
  std::vector<double>              x(n), y(n), w(n);
  for (std::size_t i = 0; i < n; ++i)
    {
      x[i]            = double(i) / n;
      const double se = 0.05 * (1 + x[i]);
      y[i]            = 2 + 3 * x[i] + se * normal(rng);
      w[i]            = 1 / (se * se);
    }
  FitProblem line;
  line.names    = {"a", "b"};
  line.positive = {false, false};
  line.start    = Eigen::Vector2d(0.5, 0.5);
  line.y        = y;
  line.weight   = w;
  line.model    = [&x](const VectorXd                 &t,
                    const std::vector<std::size_t> &idx,
                    VectorXd                       &f,
                    MatrixXd                       &J) {
    for (std::size_t k = 0; k < idx.size(); ++k)
      {
        f[k]    = t[0] + t[1] * x[idx[k]];
        J(k, 0) = 1;
        J(k, 1) = x[idx[k]];
      }
  };
  SECTION("weighted linear fit = normal equations, covariance s^2 (X^T W X)^-1")
  {
    MatrixXd X(n, 2);
    for (std::size_t i = 0; i < n; ++i)
      X(i, 0) = 1, X(i, 1) = x[i];
    const Eigen::Map<const VectorXd> yv(y.data(), n), wv(w.data(), n);
    const MatrixXd                   A = X.transpose() * wv.asDiagonal() * X;
    const VectorXd  c   = A.ldlt().solve(X.transpose() * wv.asDiagonal() * yv);
    const VectorXd  r   = yv - X * c;
    const double    s2  = (wv.array() * r.array().square()).sum() / (n - 2);
    const MatrixXd  C   = s2 * A.inverse();
    const FitResult fit = fit_least_squares(line);
    CHECK(fit.theta[0] == Approx(c[0]).epsilon(1e-9));
    CHECK(fit.theta[1] == Approx(c[1]).epsilon(1e-9));
    CHECK(fit.covariance(0, 0) == Approx(C(0, 0)).epsilon(1e-7));
    CHECK(fit.covariance(0, 1) == Approx(C(0, 1)).epsilon(1e-7));
    CHECK(fit.upper[1] - fit.theta[1] ==
          Approx(student_t_quantile(0.975, n - 2) * std::sqrt(C(1, 1)))
            .epsilon(1e-7));
    CHECK(fit.aic == Approx(n * std::log(s2 * (n - 2) / n) + 4).epsilon(1e-9));
    const double cv = cross_validated_rmse(line, 5);
    CHECK(cv > fit.rmse); // held-out error above the in-sample error ...
    CHECK(cv <
          1.2 * fit.rmse); // ... but close for a correct two-parameter model
  }
  SECTION(
    "quantile regression: the exact L1 optimum of a line, and the 0.9 quantile of y = 1 + 2 x + N(0, 0.1^2)")
  {
    const std::size_t   m = 100;
    std::vector<double> xq(m), yq(m);
    for (std::size_t i = 0; i < m; ++i)
      xq[i] = double(i) / m, yq[i] = 1 + 2 * xq[i] + 0.1 * normal(rng);
    FitProblem q = line;
    q.y          = yq;
    q.weight.assign(m, 1.0);
    q.model = [&xq](const VectorXd                 &t,
                    const std::vector<std::size_t> &idx,
                    VectorXd                       &f,
                    MatrixXd                       &J) {
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          f[k]    = t[0] + t[1] * xq[idx[k]];
          J(k, 0) = 1;
          J(k, 1) = xq[idx[k]];
        }
    };
    const double tau     = 0.9;
    auto         loss_of = [&](double a, double b) {
      double l = 0;
      for (std::size_t i = 0; i < m; ++i)
        {
          const double r = yq[i] - (a + b * xq[i]);
          l += r * (tau - (r < 0));
        }
      return l;
    };
    // The LP optimum of a two-parameter linear quantile regression passes
    // through two data points: the best line through any pair is the exact
    // minimum.
    double best = INFINITY;
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t j = i + 1; j < m; ++j)
        {
          const double b = (yq[j] - yq[i]) / (xq[j] - xq[i]);
          best           = std::min(best, loss_of(yq[i] - b * xq[i], b));
        }
    QuantileOptions o;
    o.bootstrap            = 100;
    const FitResult fit    = fit_quantile(q, tau, o);
    const double    a_true = 1 + 0.1 * 1.2815515655; // 1 + sigma z_0.9
    INFO("a " << fit.theta[0] << " [" << fit.lower[0] << ", " << fit.upper[0]
              << "], b " << fit.theta[1] << " [" << fit.lower[1] << ", "
              << fit.upper[1] << "], " << fit.iterations
              << " reweightings, loss " << fit.check_loss << " vs exact "
              << best);
    CHECK(fit.check_loss == Approx(best).epsilon(1e-6));
    CHECK(std::abs(fit.fraction_below - tau) <=
          2.0 / m); // an L1 solution interpolates k = 2 points
    CHECK(fit.check_loss <= loss_of(a_true, 2.0));
    // One data set: the true quantile line within 3 bootstrap standard errors.
    CHECK(std::abs(fit.theta[0] - a_true) <= 3 * fit.stderr_[0]);
    CHECK(std::abs(fit.theta[1] - 2.0) <= 3 * fit.stderr_[1]);
    CHECK(fit.lower[0] < fit.theta[0]);
    CHECK(fit.upper[1] > fit.theta[1]);
  }
  SECTION("a parameter the data cannot identify is named")
  {
    FitProblem bad = line;
    bad.names      = {"a", "b", "c"};
    bad.positive   = {false, false, false};
    bad.start      = Eigen::Vector3d(0.5, 0.5, 0.5);
    bad.model      = [&x](const VectorXd                 &t,
                     const std::vector<std::size_t> &idx,
                     VectorXd                       &f,
                     MatrixXd                       &J) {
      for (std::size_t k = 0; k < idx.size(); ++k)
        { // b and c enter only as b + c
          f[k]    = t[0] + (t[1] + t[2]) * x[idx[k]];
          J(k, 0) = 1;
          J(k, 1) = J(k, 2) = x[idx[k]];
        }
    };
    try
      {
        fit_least_squares(bad);
        FAIL("no NotIdentifiable");
      }
    catch (const NotIdentifiable &e)
      {
        CHECK((e.parameter() == "b" || e.parameter() == "c"));
        CHECK(contains(e.what(), "cannot separate"));
      }
    FitProblem two = line;
    two.y          = {1.0, 2.0};
    two.weight     = {1.0, 1.0};
    CHECK_THROWS_AS(fit_least_squares(two),
                    NotIdentifiable); // 2 points, 2 parameters
  }
  SECTION("model Jacobians against finite differences, values against the laws")
  {
    FitData                                d;
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < 50; ++i)
      {
        d.gamma_dot.push_back(
          std::exp(std::log(1e-3) + u(rng) * std::log(1e4)));
        d.p.push_back(50 + 500 * u(rng));
      }
    d.d     = 0.002;
    d.rho_p = 2500;
    for (int i = 0; i < 50; ++i)
      d.I.push_back(d.gamma_dot[i] * d.d / std::sqrt(d.p[i] / d.rho_p));
    const std::vector<std::pair<ModelSpec, VectorXd>> specs = {
      {yield_surface_model(d, YieldForm::constant),
       Eigen::Matrix<double, 1, 1>(0.4)},
      {yield_surface_model(d, YieldForm::linear), Eigen::Vector2d(0.4, 1e-4)},
      {yield_surface_model(d, YieldForm::exponential),
       Eigen::Vector3d(0.35, 0.1, 150)},
      {stretched_exponential_model(d, YieldForm::constant),
       Eigen::Vector3d(0.4, 0.05, 0.6)},
      {stretched_exponential_model(d, YieldForm::linear),
       Eigen::Vector4d(0.4, 1e-4, 0.05, 0.6)},
      {stretched_exponential_model(d, YieldForm::exponential),
       (VectorXd(5) << 0.35, 0.1, 150, 0.05, 0.6).finished()},
      {lower_bound_model(d), Eigen::Vector3d(0.3, 0.02, 0.4)},
      {mu_of_I_model(d), Eigen::Vector3d(0.3, 0.6, 0.01)},
      {power_law_model(d), Eigen::Vector2d(0.35, 0.05)}};
    for (const auto &[spec, theta] : specs)
      {
        check_jacobian(spec, theta, d.size());
        if (spec.model == "lower_bound")
          continue;
        std::vector<std::size_t> idx(d.size());
        for (std::size_t i = 0; i < idx.size(); ++i)
          idx[i] = i;
        VectorXd f(d.size());
        MatrixXd J(d.size(), theta.size());
        spec.f(theta, idx, f, J);
        const law::Law l = spec.to_law(theta);
        for (std::size_t i = 0; i < d.size(); ++i)
          {
            INFO(spec.model << " " << spec.form);
            CHECK(f[i] == Approx(law::evaluate(l, d.gamma_dot[i], d.p[i]).mu)
                            .epsilon(1e-12));
          }
      }
  }
}

TEST_CASE("calibration: the evolution law with CVODES and its sensitivities",
          "[calibration]")
{
  const EvolutionParameters p{3.0, 0.35, 0.05};
  SECTION("constant strain rate: CVODES against the closed form")
  {
    TransientData w;
    for (int k = 1; k <= 40; ++k)
      w.t.push_back(0.05 * k), w.gamma_dot.push_back(0.7), w.a.push_back(0);
    const EvolutionSolution s   = integrate_evolution(w, p, false);
    double                  err = 0;
    for (std::size_t k = 0; k < w.size(); ++k)
      {
        const double exact =
          p.a_ss + (p.a_0 - p.a_ss) * std::exp(-p.beta * 0.7 * w.t[k]);
        err = std::max(err, std::abs(s.a[k] - exact));
      }
    INFO("max error " << err << " in " << s.steps << " steps");
    CHECK(err < 1e-8);
    const auto closed = evolution_closed_form(w, p);
    CHECK(closed[10] ==
          Approx(p.a_ss + (p.a_0 - p.a_ss) * std::exp(-p.beta * 0.7 * w.t[10]))
            .epsilon(1e-14));
  }
  SECTION(
    "a varying strain rate (piecewise linear) against the closed form with Gamma(t)")
  {
    TransientData w;
    for (int k = 0; k <= 30; ++k)
      w.t.push_back(0.1 * k), w.gamma_dot.push_back(0.2 + 0.5 * std::sin(k)),
        w.a.push_back(0);
    for (auto &g : w.gamma_dot)
      g = std::abs(g);
    const EvolutionSolution s      = integrate_evolution(w, p, false);
    const auto              closed = evolution_closed_form(w, p);
    double                  err    = 0;
    for (std::size_t k = 0; k < w.size(); ++k)
      err = std::max(err, std::abs(s.a[k] - closed[k]));
    INFO("max error " << err);
    CHECK(err < 1e-8);
  }
  SECTION(
    "forward sensitivities against central finite differences (relative 1e-6)")
  {
    TransientData w;
    for (int k = 1; k <= 25; ++k)
      w.t.push_back(0.08 * k), w.gamma_dot.push_back(0.5 + 0.02 * k),
        w.a.push_back(0);
    const EvolutionSolution s       = integrate_evolution(w, p, true);
    const double            base[3] = {p.beta, p.a_ss, p.a_0};
    for (int j = 0; j < 3; ++j)
      {
        double plus[3]  = {base[0], base[1], base[2]},
               minus[3] = {base[0], base[1], base[2]};
        const double h  = 1e-4 * std::max(std::abs(base[j]), 0.1);
        plus[j] += h;
        minus[j] -= h;
        // Tight tolerances for the differenced solves: their noise is rtol |a|
        // / h.
        const EvolutionTolerances tight{1e-13, 1e-15};
        const auto                ap =
          integrate_evolution(w, {plus[0], plus[1], plus[2]}, false, tight).a;
        const auto am =
          integrate_evolution(w, {minus[0], minus[1], minus[2]}, false, tight)
            .a;
        double err = 0, scale = 0;
        for (std::size_t k = 0; k < w.size(); ++k)
          {
            err   = std::max(err,
                           std::abs((ap[k] - am[k]) / (2 * h) -
                                    s.sensitivity(k, j)));
            scale = std::max(scale, std::abs(s.sensitivity(k, j)));
          }
        INFO("parameter " << j << ": max |FD - CVODES| " << err << ", max |s| "
                          << scale);
        CHECK(err <= 1e-6 * scale);
      }
    // And the exact sensitivities of the closed form (constant-rate pieces
    // integrate exactly).
    const auto gamma = w.accumulated_strain();
    for (std::size_t k = 0; k < w.size(); ++k)
      {
        const double e = std::exp(-p.beta * gamma[k]);
        CHECK(s.sensitivity(k, 0) ==
              Approx(-(p.a_0 - p.a_ss) * gamma[k] * e).epsilon(1e-6));
        CHECK(s.sensitivity(k, 1) == Approx(1 - e).epsilon(1e-6));
        CHECK(s.sensitivity(k, 2) == Approx(e).epsilon(1e-6));
      }
  }
  SECTION("Gauss-Newton recovers beta, a_ss, a_0 inside its 95 % intervals")
  {
    std::mt19937_64                  rng(9);
    std::normal_distribution<double> normal(0.0, 1.0);
    int                              covered[3] = {0, 0, 0};
    const int                        trials     = 20;
    for (int trial = 0; trial < trials; ++trial)
      {
        TransientData w;
        for (int k = 1; k <= 20; ++k)
          w.t.push_back(0.1 * k), w.gamma_dot.push_back(1.0);
        w.a = evolution_closed_form(w, p);
        for (auto &a : w.a)
          a += 0.005 * normal(rng);
        w.a_stderr.assign(w.size(), 0.005);
        const FitResult r        = fit_evolution(w);
        const double    truth[3] = {p.beta, p.a_ss, p.a_0};
        for (int j = 0; j < 3; ++j)
          covered[j] += r.lower[j] <= truth[j] && truth[j] <= r.upper[j];
        CHECK(r.iterations < 30);
      }
    INFO("coverage beta " << covered[0] << ", a_ss " << covered[1] << ", a_0 "
                          << covered[2] << " of " << trials);
    for (int j = 0; j < 3; ++j)
      CHECK(covered[j] >= 16); // 95 %: P(<= 15 of 20) = 1.6 %
    TransientData exact;
    for (int k = 1; k <= 10; ++k)
      exact.t.push_back(0.2 * k), exact.gamma_dot.push_back(1.0);
    exact.a           = evolution_closed_form(exact, p);
    const FitResult r = fit_evolution(exact);
    CHECK(r.theta[0] == Approx(p.beta).epsilon(1e-6));
    CHECK(r.theta[1] == Approx(p.a_ss).epsilon(1e-6));
    CHECK(r.theta[2] == Approx(p.a_0).epsilon(1e-6));
  }
  SECTION("a large beta integrates: CVODES works in the strain, where the "
          "coefficient is constant")
  {
    // Rates that jump by a factor 10 from window to window, and betas whose
    // start-up is over within a small fraction of the first window: in the
    // time this failed (flag -3/-4 at t = 0).
    TransientData w;
    for (int k = 1; k <= 30; ++k)
      w.t.push_back(0.1 * k), w.gamma_dot.push_back(k % 2 ? 0.1 : 1.0),
        w.a.push_back(0);
    // 3e4: beta Gamma up to 9e3 (CVODES); 1e30: exp(-beta Gamma) underflows
    // from the first window on (a = a_ss exactly).
    for (const double beta : {1e2, 1e4, 3e4, 1e30})
      {
        const EvolutionParameters big{beta, 0.35, 0.05};
        const EvolutionSolution   s      = integrate_evolution(w, big, true);
        const auto                closed = evolution_closed_form(w, big);
        for (std::size_t k = 0; k < w.size(); ++k)
          CHECK(s.a[k] == Approx(closed[k]).margin(1e-9));
      }
  }
  SECTION("a start-up over by the first window is refused, naming beta and "
          "the window")
  {
    // beta = 300: the change is over by a strain of 0.02; the first window
    // is at a strain of 0.1.
    std::mt19937_64                  rng(4);
    std::normal_distribution<double> normal(0.0, 1.0);
    TransientData                    w;
    for (int k = 1; k <= 40; ++k)
      w.t.push_back(0.1 * k), w.gamma_dot.push_back(1.0);
    w.a = evolution_closed_form(w, {300.0, 0.35, 0.05});
    for (auto &a : w.a)
      a += 0.005 * normal(rng);
    w.a_stderr.assign(w.size(), 0.005);
    try
      {
        fit_evolution(w);
        FAIL("no refusal");
      }
    catch (const NotIdentifiable &e)
      {
        CHECK(e.parameter() == "beta");
        INFO(e.what());
        CHECK(std::string(e.what()).find("first window (at a strain of 0.1)") !=
              std::string::npos);
      }
  }
  SECTION("too few windows name beta")
  {
    const TransientData w =
      TransientData::from_strain({0.1, 0.2, 0.3}, {0.1, 0.2, 0.25});
    try
      {
        fit_evolution(w);
        FAIL("no error");
      }
    catch (const NotIdentifiable &e)
      {
        CHECK(e.parameter() == "beta");
      }
  }
}

namespace
{

  // The laws the synthetic files are generated from, with the names and true
  // values of the fitted parameters (power law: mu_ref at the fit's
  // gamma_dot_ref, see below).
  struct Truth
  {
    std::string model, form;
    law::Law    law;
  };

  std::vector<Truth>
  truths()
  {
    law::StretchedExponential se;
    se.mu_max.mu_max                 = 0.4;
    se.gamma_dot_0                   = 0.05;
    se.alpha                         = 0.5;
    law::StretchedExponential se_exp = se;
    se_exp.mu_max.form               = law::YieldSurface::Form::exponential;
    se_exp.mu_max.mu_max             = 0.35;
    se_exp.mu_max.delta              = 0.15;
    se_exp.mu_max.p_0                = 150;
    law::MuOfI           mi{0.3, 0.6, 0.005, 0.0022, 2000};
    law::PowerLaw        pl{0.35, 1.0, 0.05};
    law::RateIndependent ri;
    ri.mu_max.form   = law::YieldSurface::Form::linear;
    ri.mu_max.mu_max = 0.3;
    ri.mu_max.slope  = 2e-4;
    return {{"stretched_exponential", "constant", se},
            {"stretched_exponential", "exponential", se_exp},
            {"mu_of_I", "", mi},
            {"power_law", "", pl},
            {"rate_independent", "linear", ri}};
  }

  YieldForm
  form_of(const std::string &f)
  {
    return f == "linear"      ? YieldForm::linear :
           f == "exponential" ? YieldForm::exponential :
                                YieldForm::constant;
  }

  // The true parameter values in the fit's parametrisation.
  std::map<std::string, double>
  true_parameters(const Truth &t, const FitData &d)
  {
    nlohmann::json                p = law::parameters_to_json(t.law);
    std::map<std::string, double> out;
    for (const auto &[k, v] : p.items())
      if (v.is_number())
        out[k] = v.get<double>();
    if (t.model == "power_law")
      {
        // The fit fixes gamma_dot_ref at the geometric mean rate: mu_ref there.
        const auto fitted = std::get<law::PowerLaw>(
          power_law_model(d).to_law(Eigen::Vector2d(1.0, 1.0)));
        const auto &pl = std::get<law::PowerLaw>(t.law);
        out["mu_ref"] =
          pl.mu_ref * std::pow(fitted.gamma_dot_ref / pl.gamma_dot_ref, pl.n);
      }
    return out;
  }

  ModelSpec
  spec_of(const Truth &t, const FitData &d)
  {
    if (t.model == "stretched_exponential")
      return stretched_exponential_model(d, form_of(t.form));
    if (t.model == "rate_independent")
      return yield_surface_model(d, form_of(t.form));
    if (t.model == "mu_of_I")
      return mu_of_I_model(d);
    return power_law_model(d);
  }

  FitData
  fit_data(const Selection     &sel,
           double               d_mean,
           double               rho_p,
           std::vector<double> &mu,
           std::vector<double> &w)
  {
    FitData d;
    d.d     = d_mean;
    d.rho_p = rho_p;
    mu.clear();
    w.clear();
    for (const auto &b : sel.bins)
      {
        d.gamma_dot.push_back(b.gamma_dot);
        d.p.push_back(b.p);
        d.I.push_back(b.I);
        mu.push_back(b.mu);
        w.push_back(1 / (b.mu_stderr * b.mu_stderr));
      }
    return d;
  }

} // namespace

TEST_CASE(
  "calibration: synthetic fields files from each law, recovery and coverage",
  "[calibration]")
{
  TempDir dir;
  SECTION(
    "fields.h5 -> law.json: the true family by held-out error, parameters inside their intervals")
  {
    unsigned seed = 7;
    for (const Truth &t : truths())
      {
        SyntheticOptions o;
        o.seed                 = seed++;
        const std::string path = dir / ("fields_" + t.model + t.form + ".h5");
        write_fields(path, synthetic_fields(t.law, o));
        const std::string  out = dir / ("law_" + t.model + t.form + ".json");
        std::ostringstream log;
        CalibrationOptions options;
        options.bootstrap        = 20;
        options.shearing_time    = 10.0;
        options.model            = t.model;
        const nlohmann::json doc = calibrate_file(path, out, options, log);
        INFO(t.model << " " << t.form << "\n" << log.str());
        CHECK(doc == read_json(out));
        CHECK(doc["model"] == t.model);
        // The held-out error picks the true family. The power law is the
        // gamma_dot_0 -> infinity limit of the stretched exponential (1 -
        // exp(-x^alpha) ~ x^alpha), so for power-law data the two may tie: then
        // the power law must be within 1 % of the best held-out error.
        if (t.model != "power_law")
          {
            CHECK(doc["fit"]["best_by_cv"] == t.model);
          }
        else
          {
            double best = INFINITY, own = NAN;
            for (const auto &c : doc["candidates"])
              if (c["status"] == "ok")
                {
                  best = std::min(best, c["fit"]["cv_rmse"].get<double>());
                  if (c["model"] == "power_law")
                    own = c["fit"]["cv_rmse"].get<double>();
                }
            CHECK(own <= 1.01 * best);
          }
        if (!t.form.empty())
          CHECK(doc["parameters"]["mu_max_form"] == t.form);
        // The laws' own reader takes the file (DESIGN §6 layout), and it is the
        // fitted law.
        const law::Law back = law::read_law_file(out);
        CHECK(law::model_name(back) == t.model);
        const Selection sel =
          select_bins(read_fields(path), options.selection, path);
        std::vector<double> mu, w;
        const FitData       d = fit_data(sel, o.d_mean, o.rho_p, mu, w);
        for (const auto &[name, value] : true_parameters(t, d))
          {
            if (name == "beta" || name == "gamma_dot_ref" || name == "d" ||
                name == "rho_p")
              continue;
            // One file: within 3 standard errors (99.7 %); the 95 % coverage is
            // the next section's.
            INFO(name << " = " << doc["parameters"][name] << ", truth " << value
                      << ", ci95 " << doc["uncertainty"][name]["ci95"]);
            CHECK(std::abs(doc["parameters"][name].get<double>() - value) <=
                  3 * doc["uncertainty"][name]["stderr"].get<double>());
          }
        for (const char *key : {"rmse", "aic", "cv_rmse", "n_points"})
          CHECK(doc["fit"].contains(key));
        if (t.model == "rate_independent")
          { // fitted to the flowing bins, the top of the rate range
            const auto n_flowing =
              doc["fit"]["flowing_bins"]["count"].get<std::size_t>();
            CHECK(doc["fit"]["n_points"] == n_flowing);
            CHECK(n_flowing > sel.bins.size() / 5);
            CHECK(n_flowing < sel.bins.size() / 2);
          }
        else
          {
            CHECK(doc["fit"]["n_points"] == sel.bins.size());
          }
        CHECK(doc["fit"]["rmse"].get<double>() ==
              Approx(o.mu_noise).epsilon(0.15));
        CHECK(doc["candidates"].size() == 5);
        CHECK(doc["source"]["selection"]["used"] == sel.bins.size());
        // The anisotropy's lower envelope (claim 3): the generator's
        // gamma_dot_0 and alpha.
        const auto &lb = doc["claims"]["3_lower_envelope"];
        if (t.model != "rate_independent")
          {
            INFO(lb.dump());
            CHECK(lb["parameters"]["gamma_dot_0"].get<double>() ==
                  Approx(o.a_gamma_dot_0).epsilon(0.25));
            CHECK(lb["parameters"]["alpha"].get<double>() ==
                  Approx(o.a_alpha).epsilon(0.15));
            CHECK(lb["fraction_below"].get<double>() ==
                  Approx(options.tau_lower).margin(0.01));
            // The span the envelope was fitted over holds its rate scale, and
            // the lowest anisotropy per rate class rises with the rate, as the
            // generator's envelope does.
            const auto &span = lb["strain_rate_span"];
            CHECK(span["min"].get<double>() < o.a_gamma_dot_0);
            CHECK(o.a_gamma_dot_0 < span["max"].get<double>());
            // Every moving bin falls in a class (none has fewer than 5 here).
            std::size_t in_classes = 0;
            for (const auto &c : span["envelope_shape"])
              in_classes += c["bins"].get<std::size_t>();
            CHECK(in_classes == span["moving_bins"].get<std::size_t>());
            CHECK(contains(lb["gamma_dot_0_position"].get<std::string>(),
                           "inside the range"));
            const auto &shape = span["envelope_shape"];
            REQUIRE(shape.size() >= 3);
            CHECK(shape.back()["a_lower"].get<double>() >
                  shape.front()["a_lower"].get<double>() + 0.05);
            // s_0 / d = gamma_dot_0 T
            CHECK(doc["claims"]["4_shear_path"]["from_lower_envelope"]["value"]
                    .get<double>() ==
                  Approx(lb["parameters"]["gamma_dot_0"].get<double>() * 10.0));
          }
        CHECK(
          contains(doc["claims"]["5_evolution"]["status"].get<std::string>(),
                   "missing"));
        CHECK(
          contains(log.str(),
                   "used " + std::to_string(sel.bins.size()) + " of 384 bins"));
      }
  }
  SECTION("coverage of the 95 % intervals over 30 seeds, every law")
  {
    const int seeds = 30;
    for (const Truth &t : truths())
      {
        std::map<std::string, int> covered;
        for (int s = 1; s <= seeds; ++s)
          {
            SyntheticOptions o;
            o.seed             = 100 + s;
            const FieldsData f = synthetic_fields(t.law, o);
            const Selection  sel =
              select_bins(f, SelectionOptions{}, "synthetic");
            std::vector<double> mu, w;
            const FitData       d     = fit_data(sel, o.d_mean, o.rho_p, mu, w);
            const ModelSpec     spec  = spec_of(t, d);
            const FitResult     r     = fit_least_squares(spec.problem(mu, w));
            const auto          truth = true_parameters(t, d);
            for (std::size_t j = 0; j < r.names.size(); ++j)
              {
                const double v = truth.at(r.names[j]);
                covered[r.names[j]] += r.lower[j] <= v && v <= r.upper[j];
              }
          }
        for (const auto &[name, c] : covered)
          {
            INFO(t.model << " " << t.form << ": " << name << " covered " << c
                         << " of " << seeds);
            CHECK(c >= 25); // 95 %: P(X <= 24 | n = 30) = 0.8 %
            WARN(t.model << " " << t.form << ": " << name
                         << " inside its 95 % interval in " << c << " of "
                         << seeds);
          }
      }
  }
}

TEST_CASE(
  "calibration: degenerate and corrupt fields files give named errors, exit 2",
  "[calibration]")
{
  TempDir                   dir;
  law::StretchedExponential se;
  se.mu_max.mu_max = 0.4;
  se.gamma_dot_0   = 0.05;
  se.alpha         = 0.5;
  SyntheticOptions o;
  auto             refused = [&](const FieldsData        &f,
                     const std::string       &name,
                     const std::string       &entry,
                     const std::string       &reason,
                     std::vector<std::string> extra = {}) {
    const std::string path = dir / (name + ".h5");
    write_fields(path, f);
    std::vector<std::string> args = {"calibrate",
                                     path,
                                     "-o",
                                     dir / (name + ".json")};
    args.insert(args.end(), extra.begin(), extra.end());
    const CliResult r = run_cli(args);
    INFO(name << ": " << r.err);
    CHECK(r.status == 2);
    CHECK(contains(r.err, entry));
    CHECK(contains(r.err, reason));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1); // one line
    CHECK_FALSE(fs::exists(dir / (name + ".json"))); // nothing written
    CHECK_FALSE(fs::exists(dir / (name + ".json.tmp")));
  };
  SECTION("all bins at rest")
  {
    FieldsData f = synthetic_fields(se, o);
    for (auto &g : f.fields["strain_rate"])
      if (std::isfinite(g))
        g = 0;
    refused(f, "rest", "parameters/gamma_dot_0", "at rest");
    // ... nor the yield value of a rate-independent law: a packing at rest is
    // below it.
    refused(f,
            "rest_ri",
            "parameters/mu_max",
            "bins flow",
            {"--model", "rate_independent"});
  }
  SECTION(
    "rate_independent on creeping data: mu_max is the flowing bins' stress ratio, not the mean")
  {
    // Stretched-exponential data: mu -> 0.4 in the band, far below it where the
    // bins creep.
    const std::string path = dir / "se_for_ri.h5";
    write_fields(path, synthetic_fields(se, o));
    const CliResult r = run_cli({"calibrate",
                                 path,
                                 "-o",
                                 dir / "se_ri.json",
                                 "--model",
                                 "rate_independent"});
    INFO(r.err);
    REQUIRE(r.status == 0);
    const auto   doc = read_json(dir / "se_ri.json");
    const double threshold =
      doc["fit"]["flowing_bins"]["strain_rate_min"].get<double>();
    const Selection sel =
      select_bins(read_fields(path), SelectionOptions{}, path);
    double      flowing_sum = 0, all_sum = 0;
    std::size_t flowing = 0;
    for (const auto &b : sel.bins)
      {
        all_sum += b.mu;
        if (b.gamma_dot > threshold)
          flowing_sum += b.mu, ++flowing;
      }
    CHECK(flowing == doc["fit"]["flowing_bins"]["count"].get<std::size_t>());
    const double mu_max = doc["parameters"]["mu_max"].get<double>();
    const double at_median_p =
      mu_max + (doc["parameters"].contains("mu_max_slope") ?
                  doc["parameters"]["mu_max_slope"].get<double>() * 300 :
                  0.0);
    INFO("mu_max " << mu_max << " (form " << doc["parameters"]["mu_max_form"]
                   << "), flowing mean " << flowing_sum / flowing
                   << ", all-bins mean " << all_sum / sel.bins.size());
    // The flowing bins (gamma_dot > 0.1 x the band's ~ 5 /s, i.e. > 10
    // gamma_dot_0) sit at 0.4 (1 - exp(-sqrt(10))) = 0.383 and above; the mean
    // over all bins is ~0.29.
    CHECK(at_median_p == Approx(flowing_sum / flowing).epsilon(0.03));
    CHECK(at_median_p > 0.37);
    CHECK(all_sum / sel.bins.size() < 0.33);
  }
  SECTION("one strain rate only")
  {
    FieldsData f = synthetic_fields(se, o);
    for (auto &g : f.fields["strain_rate"])
      if (std::isfinite(g))
        g = 0.3;
    refused(f, "one_rate", "parameters/alpha", "one strain rate");
  }
  SECTION(
    "no rate dependence in the data: the stretched exponential's rate scale is named")
  {
    law::RateIndependent ri;
    ri.mu_max.mu_max = 0.3;
    refused(synthetic_fields(ri, o),
            "flat",
            "parameters/gamma_dot_0",
            "",
            {"--model", "stretched_exponential"});
    // and the lower envelope of a flat anisotropy is reported as not resolved,
    // not as numbers
    FieldsData f = synthetic_fields(ri, o);
    for (auto &a : f.fields["anisotropy"])
      if (std::isfinite(a))
        a = 0.3 + 0.01 * double((&a - f.fields["anisotropy"].data()) % 7);
    const std::string path = dir / "flat_a.h5";
    write_fields(path, f);
    std::ostringstream log;
    const auto         doc = calibrate(
      read_fields(path), TransientInput{}, CalibrationOptions{}, path, log);
    INFO(doc["claims"]["3_lower_envelope"].dump());
    CHECK(contains(doc["claims"]["3_lower_envelope"].value("status", ""),
                   "not fitted"));
    // The refusal shows why: the strain rates spanned, and a flat shape (the
    // anisotropy lies in [0.30, 0.36] by construction).
    const auto &span = doc["claims"]["3_lower_envelope"]["strain_rate_span"];
    CHECK(contains(doc["claims"]["3_lower_envelope"].value("status", ""),
                   "decades"));
    REQUIRE(span["envelope_shape"].size() >= 2);
    for (const auto &c : span["envelope_shape"])
      {
        CHECK(c["a_lower"].get<double>() >= 0.3 - 1e-12);
        CHECK(c["a_lower"].get<double>() <= 0.36 + 1e-12);
      }
  }
  SECTION("the envelope's shape: an anisotropy rising with the strain rate")
  {
    // a = 0.3 + 0.02 ln(gamma_dot / 1 /s) in every bin: the lowest anisotropy
    // of a rate class lies between the values at the class's edges, which
    // split [min, max] in equal steps of log(rate).
    law::RateIndependent ri;
    ri.mu_max.mu_max = 0.3;
    FieldsData  f    = synthetic_fields(ri, o);
    const auto &rate = f.fields["strain_rate"];
    auto       &a    = f.fields["anisotropy"];
    for (std::size_t b = 0; b < a.size(); ++b)
      if (std::isfinite(a[b]) && rate[b] > 0)
        a[b] = 0.3 + 0.02 * std::log(rate[b]);
    const std::string path = dir / "rising_a.h5";
    write_fields(path, f);
    std::ostringstream log;
    const auto         doc = calibrate(
      read_fields(path), TransientInput{}, CalibrationOptions{}, path, log);
    const auto &span = doc["claims"]["3_lower_envelope"]["strain_rate_span"];
    INFO(span.dump());
    const double lo = span["min"].get<double>(), hi = span["max"].get<double>();
    const auto  &shape = span["envelope_shape"];
    REQUIRE(shape.size() >= 3);
    const double step = std::log(hi / lo) / 8; // 8 classes: > 80 moving bins
    REQUIRE(span["moving_bins"].get<std::size_t>() >= 80);
    for (const auto &c : shape)
      {
        const double centre = std::log(c["gamma_dot"].get<double>());
        const double a_low  = c["a_lower"].get<double>();
        CHECK(a_low >= 0.3 + 0.02 * (centre - step / 2) - 1e-9);
        CHECK(a_low <= 0.3 + 0.02 * (centre + step / 2) + 1e-9);
      }
    CHECK(shape.back()["a_lower"].get<double>() >
          shape.front()["a_lower"].get<double>());
  }
  SECTION("too few bins")
  {
    SyntheticOptions small = o;
    small.n_r              = 4; // 8 bins below the surface, all selected
    small.n_z              = 3;
    refused(synthetic_fields(se, small),
            "few",
            "parameters/mu_max",
            "too few bins");
  }
  SECTION("missing datasets and wrong shapes")
  {
    FieldsData f = synthetic_fields(se, o);
    f.fields.erase("mu");
    refused(f, "no_mu", "/fields/mu", "missing");
    // A field of the wrong shape, written by hand.
    const FieldsData  good = synthetic_fields(se, o);
    const std::string path = dir / "shape.h5";
    {
      Hdf5File h(path, Hdf5File::Mode::truncate);
      h.write("/grid/r", good.r);
      h.write("/grid/z", good.z);
      for (const auto &[name, v] : good.fields)
        h.write("/fields/" + name, v, {good.n_z(), good.n_r()});
      h.write("/fields/pressure_stderr", std::vector<double>(6, 1.0), {2, 3});
      for (const char *a :
           {"R_i", "R_s", "R_o", "H", "Omega", "d_mean", "rho_p"})
        h.write_attribute(a, 1.0);
      for (const char *a : {"geometry", "coordinates", "source", "scene"})
        h.write_attribute(a, std::string("rz"));
    }
    CliResult r = run_cli({"calibrate", path, "-o", dir / "shape.json"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "/fields/pressure_stderr is not n_z x n_r"));
    // Not an HDF5 file; a file without /grid.
    std::ofstream(dir / "text.h5") << "not hdf5";
    r = run_cli({"calibrate", dir / "text.h5"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "cannot open as an HDF5 file"));
    {
      Hdf5File h(dir / "empty.h5", Hdf5File::Mode::truncate);
    }
    r = run_cli({"calibrate", dir / "empty.h5"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "missing dataset /grid/r"));
    CHECK_FALSE(fs::exists(dir / "law.json"));
  }
  SECTION(
    "the CLI: default output next to the fields, the windows reported missing")
  {
    const std::string path = dir / "fields.h5";
    write_fields(path, synthetic_fields(se, o));
    const CliResult r = run_cli({"calibrate", path});
    INFO(r.err);
    CHECK(r.status == 0);
    CHECK(
      contains(r.out,
               "evolution law: missing: the fields file has neither /windows"));
    CHECK(contains(r.out, "used "));
    CHECK(fs::exists(dir / "law.json"));
    CHECK(read_json(dir / "law.json")["parameters"]["beta"] == 0.0);
  }
  SECTION(
    "time windows in the file: beta from CVODES + Gauss-Newton, in law.json")
  {
    const std::string path = dir / "fields_windows.h5";
    write_fields(path, synthetic_fields(se, o));
    TransientData w;
    for (int k = 1; k <= 16; ++k)
      w.t.push_back(0.25 * k), w.gamma_dot.push_back(0.8);
    w.a = evolution_closed_form(w, {2.5, 0.38, 0.06});
    std::mt19937_64                  rng(5);
    std::normal_distribution<double> normal(0.0, 0.004);
    for (auto &a : w.a)
      a += normal(rng);
    w.a_stderr.assign(w.size(), 0.004);
    append_transient(path, w);
    const CliResult r = run_cli({"calibrate",
                                 path,
                                 "-o",
                                 dir / "w.json",
                                 "--model",
                                 "stretched_exponential"});
    INFO(r.err << r.out);
    REQUIRE(r.status == 0);
    const auto  doc = read_json(dir / "w.json");
    const auto &ci  = doc["uncertainty"]["beta"]["ci95"];
    INFO(doc["claims"]["5_evolution"].dump());
    CHECK(ci[0].get<double>() <= 2.5);
    CHECK(ci[1].get<double>() >= 2.5);
    CHECK(doc["parameters"]["beta"].get<double>() == Approx(2.5).epsilon(0.1));
    CHECK(
      doc["claims"]["4_shear_path"]["from_evolution"]["value"].get<double>() ==
      Approx(1 / doc["parameters"]["beta"].get<double>()));
  }
}

namespace
{

  // Henann & Kamrin's glass beads on the quick scene's grid (38 x 16 bins, 2.5
  // mm x 2.7 mm, H = 36 mm): the band (width 12 mm) spans 5 bins, so the
  // 5-point Laplacian's truncation error stays small against the curvature.
  const law::NonlocalFluidity glass_beads{0.38, 0.9, 0.48, 0.0022, 2000};

  SyntheticOptions
  nonlocal_grid(double mu_noise, unsigned seed)
  {
    SyntheticOptions o;
    o.n_r      = 38;
    o.n_z      = 16;
    o.H        = 0.036;
    o.mu_noise = mu_noise;
    o.seed     = seed;
    return o;
  }

  FitResult
  fit_fluidity(const FieldsData &f, FluidityStencil &stencil)
  {
    const Selection sel    = select_bins(f, SelectionOptions{}, "synthetic");
    stencil                = fluidity_stencil(f, sel, 1e-6 * f.Omega);
    const ModelSpec   spec = fluidity_model(stencil.data);
    const std::size_t n    = stencil.data.size();
    return fit_least_squares(
      spec.problem(std::vector<double>(n, 0.0), std::vector<double>(n, 1.0)));
  }

} // namespace

TEST_CASE("calibration: nonlocal fluidity from a manufactured solution",
          "[calibration]")
{
  const auto  &truth         = glass_beads;
  const double true_theta[3] = {truth.mu_s, truth.b, truth.A};
  SECTION(
    "the manufactured mu solves the fluidity equation; the model's Jacobian")
  {
    // Band centre (lap g < 0), flank (lap g > 0, mu > mu_s) and creeping tail
    // (mu < mu_s).
    for (const auto &[g, lap, p] :
         std::vector<std::tuple<double, double, double>>{{2.0, -2e4, 300},
                                                         {0.5, 5e3, 300},
                                                         {0.1, 2e3, 100},
                                                         {0.12, 1.0, 500}})
      {
        const double mu = nonlocal_mu(truth, g, lap, p);
        const double xi = truth.xi(mu).value, g_loc = truth.g_loc(mu, p).value;
        INFO("g " << g << ", lap g " << lap << ", p " << p << ": mu " << mu);
        CHECK(xi * xi * lap ==
              Approx(g - g_loc).epsilon(1e-9).margin(1e-12 * g));
      }
    CHECK(nonlocal_mu(truth, 0.1, 2e3, 100) < truth.mu_s);
    CHECK(nonlocal_mu(truth, 2.0, -2e4, 300) > truth.mu_s);
    CHECK_THROWS_AS(nonlocal_mu(truth, 100.0, 0.0, 1.0),
                    std::invalid_argument); // g above every g_loc
    const FieldsData f =
      synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 1));
    const Selection       sel = select_bins(f, SelectionOptions{}, "synthetic");
    const FluidityStencil st  = fluidity_stencil(f, sel, 0);
    std::size_t           below = 0;
    for (double mu : st.data.mu)
      below += mu < truth.mu_s;
    CHECK(below > 20); // both branches of |mu - mu_s| are in the data
    CHECK(st.data.size() - below > 20);
    check_jacobian(fluidity_model(st.data),
                   Eigen::Vector3d(0.37, 1.1, 0.4),
                   st.data.size());
    std::vector<double> mu, w;
    check_jacobian(local_limit_model(fit_data(sel, f.d_mean, f.rho_p, mu, w)),
                   Eigen::Vector2d(0.3, 2.0),
                   50);
  }
  SECTION(
    "exact fields: mu_s, b, A to the truncation error of the finite-difference Laplacian")
  {
    FluidityStencil st;
    const FitResult r =
      fit_fluidity(synthetic_nonlocal_fields(truth, nonlocal_grid(0, 1)), st);
    INFO("mu_s " << r.theta[0] << ", b " << r.theta[1] << ", A " << r.theta[2]
                 << " from " << r.n << " bins");
    CHECK(r.n == st.data.size());
    CHECK(r.theta[0] == Approx(truth.mu_s).epsilon(2e-4));
    CHECK(r.theta[1] == Approx(truth.b).epsilon(0.03));
    CHECK(r.theta[2] == Approx(truth.A).epsilon(2e-3));
  }
  SECTION("noisy mu, 8 seeds: the truth inside the 95 % intervals")
  {
    int       covered[3] = {0, 0, 0};
    const int seeds      = 8;
    for (int s = 1; s <= seeds; ++s)
      {
        FluidityStencil st;
        const FitResult r = fit_fluidity(
          synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 10 + s)), st);
        for (int j = 0; j < 3; ++j)
          covered[j] +=
            r.lower[j] <= true_theta[j] && true_theta[j] <= r.upper[j];
        WARN("seed " << s << ": mu_s " << r.theta[0] << " +- " << r.stderr_[0]
                     << ", b " << r.theta[1] << " +- " << r.stderr_[1] << ", A "
                     << r.theta[2] << " +- " << r.stderr_[2]);
      }
    for (int j = 0; j < 3; ++j)
      {
        INFO(j << ": covered " << covered[j] << " of " << seeds);
        CHECK(covered[j] >= 6); // 95 %: P(X <= 5 | n = 8) = 0.6 %
      }
  }
  SECTION(
    "the errors-in-variables limit: noisy mu makes lap g noise, b runs up and A down")
  {
    // g = gamma_dot / mu carries the noise of mu, and the 5-point Laplacian
    // multiplies it by ~4.5 / h^2: at 2.6 % relative noise in mu (0.01) it
    // swamps the band's curvature. The fit then reads the noise as "no local
    // rheology" (b large) and "less cooperativity" (A small): the signature of
    // the quick scene's DEM fields (15 % relative noise).
    FluidityStencil st;
    const FitResult r =
      fit_fluidity(synthetic_nonlocal_fields(truth, nonlocal_grid(0.01, 1)),
                   st);
    WARN("mu noise 0.01: mu_s " << r.theta[0] << ", b " << r.theta[1] << ", A "
                                << r.theta[2]);
    CHECK(r.lower[1] > 10 * truth.b);
    CHECK(r.upper[2] < truth.A);
  }
  TempDir dir;
  SECTION(
    "fields.h5 -> law.json: --model nonlocal_fluidity; a candidate, not chosen by the held-out error")
  {
    const std::string path = dir / "nonlocal.h5";
    write_fields(path,
                 synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 3)));
    CliResult r = run_cli({"calibrate",
                           path,
                           "-o",
                           dir / "nonlocal.json",
                           "--model",
                           "nonlocal_fluidity"});
    INFO(r.err << r.out);
    REQUIRE(r.status == 0);
    const auto doc = read_json(dir / "nonlocal.json");
    CHECK(doc["model"] == "nonlocal_fluidity");
    const auto back = std::get<law::NonlocalFluidity>(
      law::read_law_file(dir / "nonlocal.json"));
    for (const auto &[name, value] :
         {std::pair<std::string, double>{"mu_s", truth.mu_s},
          {"b", truth.b},
          {"A", truth.A}})
      {
        INFO(name << " = " << doc["parameters"][name] << ", ci95 "
                  << doc["uncertainty"][name]["ci95"]);
        CHECK(std::abs(doc["parameters"][name].get<double>() - value) <=
              3 * doc["uncertainty"][name]["stderr"].get<double>());
      }
    CHECK(back.A == doc["parameters"]["A"].get<double>());
    CHECK(back.d == 0.0022);
    const auto &fit = doc["fit"];
    CHECK(fit["n_points"] == fit["fluidity_equation"]["stencil_bins"]);
    CHECK(fit["fluidity_equation"]["cv_comparable"] == false);
    CHECK(std::isfinite(fit["cv_rmse"].get<double>()));
    CHECK(fit["selected_by"] == "--model");
    CHECK(contains(fit["weights"].get<std::string>(), "equal"));
    // The local limit is reported; in this quasi-static band (I < 1e-2) it
    // misreads mu_s and b.
    const auto &local = fit["local_limit"];
    REQUIRE(local["status"] == "ok");
    WARN("local limit: mu_s " << local["parameters"]["mu_s"] << ", b "
                              << local["parameters"]["b"]);
    CHECK(local["parameters"]["mu_s"].get<double>() < truth.mu_s - 0.02);
    // Without --model the held-out error chooses among the mu families only.
    r = run_cli({"calibrate", path, "-o", dir / "best.json"});
    REQUIRE(r.status == 0);
    CHECK(contains(r.out, "nonlocal_fluidity: mu_s "));
    const auto best = read_json(dir / "best.json");
    CHECK(best["model"] != "nonlocal_fluidity");
    CHECK(best["fit"]["best_by_cv"] != "nonlocal_fluidity");
    bool listed = false;
    for (const auto &c : best["candidates"])
      if (c["model"] == "nonlocal_fluidity")
        listed =
          c["status"] == "ok" && c["parameters"]["A"] == doc["parameters"]["A"];
    CHECK(listed);
  }
  SECTION(
    "no curvature, too few stencil bins: parameters/A, exit 2, nothing written")
  {
    auto refused = [&](const FieldsData  &f,
                       const std::string &name,
                       const std::string &reason) {
      const std::string path = dir / (name + ".h5");
      write_fields(path, f);
      const CliResult r = run_cli({"calibrate",
                                   path,
                                   "-o",
                                   dir / (name + ".json"),
                                   "--model",
                                   "nonlocal_fluidity"});
      INFO(name << ": " << r.err);
      CHECK(r.status == 2);
      CHECK(contains(r.err, "parameters/A"));
      CHECK(contains(r.err, reason));
      CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
      CHECK_FALSE(fs::exists(dir / (name + ".json")));
    };
    FieldsData  flat = synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 4));
    auto       &gd   = flat.fields["strain_rate"];
    const auto &mu   = flat.fields["mu"];
    for (std::size_t b = 0; b < gd.size(); ++b)
      if (std::isfinite(gd[b]))
        gd[b] = 0.5 * mu[b]; // g = 0.5 /s everywhere: lap g = 0
    refused(flat, "flat", "no curvature");
    FieldsData holes = synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 5));
    for (std::size_t b = 0; b < holes.fields["pressure"].size(); ++b)
      if ((b % holes.n_r()) % 3 == 2)
        holes.fields["pressure"][b] = NAN; // every third column has no data
    refused(holes, "holes", "only 0 of the");
  }
}
