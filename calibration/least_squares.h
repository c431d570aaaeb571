// Weighted non-linear least squares and quantile regression for the
// calibration.
//
//   minimise  sum_i w_i (y_i - f_i(theta))^2 (fit_least_squares) minimise sum_i
//   rho_tau(y_i - f_i(theta))                (fit_quantile)
//             rho_tau(u) = u (tau - [u < 0])  (the check loss of Koenker &
//             Bassett 1978)
//
// Least squares: Levenberg-Marquardt (Marquardt's diagonal scaling) or damped
// Gauss-Newton (backtracking line search), on u_j = log(theta_j) for parameters
// declared positive, so that they stay positive. Covariance of theta at the
// minimum:
//   C = s^2 (J^T W J)^{-1},  s^2 = sum w r^2 / (n - k)
// (the weights are relative: the standard errors set the weights, the scatter
// about the fit sets the scale, like scipy's absolute_sigma=False); 95 %
// intervals theta_j +- t_{0.975, n-k} sqrt(C_jj) (Student t). AIC = n ln(RSS_w
// / n) + 2k.
//
// Quantile regression: iteratively reweighted least squares (Schlossmacher
// 1973): the check loss is sum_i |r_i| c_i with c_i = tau (r_i >= 0) or 1 - tau
// (r_i < 0), written as sum_i (c_i / |r_i|) r_i^2 with the weights of the
// previous iterate
// (|r_i| floored at eps = 1e-6 mean |r|); each reweighted problem gets a few
// damped Gauss-Newton steps from the previous theta (exact in one step for
// linear models). Stops when the check loss changes by < 1e-9 relative (checked
// against the exact L1/LP optimum of a linear model in the tests); after 500
// reweightings a loss that changed by < 1e-6 relative over the last 50 is
// accepted, otherwise FitFailed. Intervals by a pairs bootstrap
// (percentiles 2.5 and 97.5). AIC of the asymmetric-Laplace likelihood: 2n
// ln(L/n) + 2k with L the check loss (Koenker & Machado 1999).
//
// A parameter the data cannot identify (no influence on f, or a direction of
// J^T W J with a relative eigenvalue below 1e-12) is reported by name
// (NotIdentifiable).
#pragma once

#include <Eigen/Dense>

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace shearband::calibration
{

  // The model at the points idx: f(k) = f_{idx[k]}(theta), J(k, j) = d f / d
  // theta_j.
  using ModelFunction = std::function<void(const Eigen::VectorXd &theta,
                                           const std::vector<std::size_t> &idx,
                                           Eigen::VectorXd                &f,
                                           Eigen::MatrixXd                &J)>;

  struct FitProblem
  {
    std::vector<std::string> names; // parameter names (as in law.json)
    std::vector<bool>   positive;   // parameters kept > 0 (fitted on log theta)
    Eigen::VectorXd     start;
    std::vector<double> y, weight; // data and weights (1 / stderr^2, or all 1)
    ModelFunction       model;

    std::size_t
    size() const
    {
      return y.size();
    }
    std::size_t
    n_params() const
    {
      return names.size();
    }
  };

  struct FitOptions
  {
    enum class Method
    {
      levenberg_marquardt,
      gauss_newton
    } method              = Method::levenberg_marquardt;
    int    max_iterations = 200;
    double step_tolerance =
      1e-10; // relative change of theta (on the fitted scale)
    double cost_tolerance = 1e-14; // relative decrease of the cost
    bool   throw_at_max_iterations =
      true; // false: return the last iterate (inner IRLS solves)
  };

  struct FitResult
  {
    std::vector<std::string> names;
    Eigen::VectorXd theta, stderr_, lower, upper; // lower/upper: 95 % interval
    Eigen::MatrixXd covariance;
    double          rss_weighted = 0, rmse = 0, aic = 0, s2 = 0, t_quantile = 0;
    double          cv_rmse    = NAN;
    double          check_loss = NAN, fraction_below = NAN; // quantile fits
    double          tau        = NAN;
    std::size_t     n          = 0;
    int             iterations = 0;
    std::string     interval_method; // "t (linearised covariance)" or "pairs
                                     // bootstrap (B = ...)"
  };

  // The data cannot identify PARAMETER (names it and says why).
  class NotIdentifiable : public std::runtime_error
  {
  public:
    NotIdentifiable(const std::string &parameter, const std::string &why)
      : std::runtime_error(parameter + ": " + why)
      , parameter_(parameter)
      , why_(why)
    {}
    const std::string &
    parameter() const
    {
      return parameter_;
    }
    const std::string &
    why() const
    {
      return why_;
    }

  private:
    std::string parameter_, why_;
  };

  // A fit that did not converge (throws, with the iterations, the last cost and
  // the last iterate, so that the caller can say which parameter ran away).
  class FitFailed : public std::runtime_error
  {
  public:
    explicit FitFailed(const std::string &what, Eigen::VectorXd last = {})
      : std::runtime_error(what)
      , last_(std::move(last))
    {}
    const Eigen::VectorXd &
    last() const
    {
      return last_;
    }

  private:
    Eigen::VectorXd last_;
  };

  // All points when idx is empty.
  FitResult
  fit_least_squares(const FitProblem               &problem,
                    const FitOptions               &options = {},
                    const std::vector<std::size_t> &idx     = {});

  // k-fold cross-validated RMSE (unweighted, in the units of y) of the
  // least-squares fit: points are assigned to folds by a fixed shuffle (seed),
  // each fold is predicted by the fit to the others. With TRAINABLE (one flag
  // per point) only the flagged points of the other folds train a fold's fit,
  // and every point of the fold is predicted: the held-out error over all the
  // data of a law fitted to a subset (rate_independent: the flowing bins).
  double
  cross_validated_rmse(const FitProblem        &problem,
                       int                      folds,
                       unsigned                 seed      = 12345,
                       const FitOptions        &options   = {},
                       const std::vector<bool> &trainable = {});

  struct QuantileOptions
  {
    int    max_iterations = 500;
    double tolerance      = 1e-9; // relative change of the check loss
    int    bootstrap =
      100; // pairs-bootstrap replicates for the intervals (0: none)
    unsigned seed = 4242;
    // IRLS stops where a reweighting no longer lowers the check loss, which
    // on a non-linear model can be far from the minimum. It also runs from
    // these starts (e.g. a nested form's solution), and the lowest check loss
    // wins.
    std::vector<Eigen::VectorXd> extra_starts;
  };

  FitResult
  fit_quantile(const FitProblem               &problem,
               double                          tau,
               const QuantileOptions          &options = {},
               const std::vector<std::size_t> &idx     = {});

  // The held-out check loss (mean per point) of the quantile fit, by k folds.
  double
  cross_validated_check_loss(const FitProblem &problem,
                             double            tau,
                             int               folds,
                             unsigned          seed = 12345);

  // Student t quantile: P(T <= t) = prob for dof degrees of freedom (dof >= 1).
  double
  student_t_quantile(double prob, double dof);

} // namespace shearband::calibration
