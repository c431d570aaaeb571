// The calibration's fitting tools: least squares with its intervals,
// quantile regression, and the identifiability checks.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "calibration/fit_models.h"
#include "calibration/least_squares.h"
#include "calibration_fixtures.h"

using namespace shearband;
using namespace shearband::calibration;
using namespace shearband::test;
using Eigen::MatrixXd;
using Eigen::VectorXd;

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

// The exponential yield form holds the constant one (delta = 0), so its
// quantile fit can never lose to it. IRLS from the least-squares start can
// stop where a reweighting no longer descends, above the constant form's
// check loss (the seed system's seventh realization did: 1.97 against 1.21);
// started also from the nested forms' fits, it must not.
TEST_CASE("quantile fit: the exponential yield form started from its nested "
          "forms does not lose to the constant form",
          "[calibration][least_squares]")
{
  // Eleven pressure levels as a column's rows of bins give, a linear envelope,
  // noise that grows with depth.
  std::mt19937                           rng(10);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double>       g(0.0, 1.0);
  FitData                                d;
  std::vector<double>                    y;
  for (int i = 0; i < 306; ++i)
    {
      const double p = 67 + 32.7 * (i % 11) + 2 * u(rng);
      d.p.push_back(p);
      d.gamma_dot.push_back(0.01);
      d.I.push_back(1e-3);
      y.push_back(0.123 + 1.15e-4 * p + 0.01 * g(rng) * (1 + (i % 11)));
    }
  d.d                               = 0.002;
  d.rho_p                           = 2000;
  const double              tau     = 0.95;
  const std::vector<double> weights = std::vector<double>(y.size(), 1.0);
  auto                      fit     = [&](YieldForm form, QuantileOptions q) {
    return fit_quantile(yield_surface_model(d, form).problem(y, weights),
                        tau,
                        q);
  };
  QuantileOptions q;
  q.bootstrap              = 0;
  const FitResult constant = fit(YieldForm::constant, q);
  const FitResult linear   = fit(YieldForm::linear, q);
  const FitResult plain    = fit(YieldForm::exponential, q);
  q.extra_starts           = nested_yield_starts(constant, linear, d.p);
  REQUIRE(q.extra_starts.size() == 4);
  const FitResult nested = fit(YieldForm::exponential, q);
  INFO("check loss: constant "
       << constant.check_loss << ", linear " << linear.check_loss
       << ", exponential " << plain.check_loss << " from its own start, "
       << nested.check_loss << " with the nested starts");
  // The case is hard: from its own start the fit stops above the constant.
  CHECK(plain.check_loss > constant.check_loss);
  CHECK(nested.check_loss <= constant.check_loss * (1 + 1e-9));
  CHECK(nested.check_loss <= plain.check_loss);
  // The linear form is its limit p_0 -> infinity: within 0.1 %.
  CHECK(nested.check_loss <= linear.check_loss * (1 + 1e-3));
  // A start of the wrong size is a usage error, not a silent skip.
  QuantileOptions wrong;
  wrong.bootstrap    = 0;
  wrong.extra_starts = {Eigen::Vector2d(0.1, 0.0)};
  CHECK_THROWS_AS(fit(YieldForm::exponential, wrong), std::invalid_argument);
}
