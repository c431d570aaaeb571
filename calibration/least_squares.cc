#include "calibration/least_squares.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>

namespace shearband::calibration
{
  namespace
  {

    using Eigen::MatrixXd;
    using Eigen::VectorXd;

    std::vector<std::size_t>
    all_points(const FitProblem &p, const std::vector<std::size_t> &idx)
    {
      if (!idx.empty())
        return idx;
      std::vector<std::size_t> all(p.size());
      std::iota(all.begin(), all.end(), 0);
      return all;
    }

    // theta <-> u (log for positive parameters).
    VectorXd
    to_u(const FitProblem &p, const VectorXd &theta)
    {
      VectorXd u = theta;
      for (std::size_t j = 0; j < p.n_params(); ++j)
        if (p.positive[j])
          {
            if (!(theta[j] > 0))
              throw std::invalid_argument(
                "fit: start value of the positive parameter " + p.names[j] +
                " is not > 0");
            u[j] = std::log(theta[j]);
          }
      return u;
    }
    VectorXd
    to_theta(const FitProblem &p, const VectorXd &u)
    {
      VectorXd theta = u;
      for (std::size_t j = 0; j < p.n_params(); ++j)
        if (p.positive[j])
          theta[j] = std::exp(u[j]);
      return theta;
    }

    struct Evaluation
    {
      VectorXd r; // y - f
      MatrixXd J; // d f / d theta
      double   cost = std::numeric_limits<double>::infinity();
    };

    // Residuals and the Jacobian at theta; cost = sum w r^2 (infinite if
    // anything is not finite).
    Evaluation
    evaluate(const FitProblem               &p,
             const std::vector<std::size_t> &idx,
             const std::vector<double>      &w,
             const VectorXd                 &theta)
    {
      Evaluation e;
      VectorXd   f(idx.size());
      e.J.resize(idx.size(), p.n_params());
      p.model(theta, idx, f, e.J);
      e.r.resize(idx.size());
      double cost = 0;
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          e.r[k] = p.y[idx[k]] - f[k];
          cost += w[k] * e.r[k] * e.r[k];
        }
      if (!std::isfinite(cost) || !e.J.allFinite())
        cost = std::numeric_limits<double>::infinity();
      e.cost = cost;
      return e;
    }

    // The Jacobian with respect to u.
    MatrixXd
    jacobian_u(const FitProblem &p, const MatrixXd &J, const VectorXd &theta)
    {
      MatrixXd Ju = J;
      for (std::size_t j = 0; j < p.n_params(); ++j)
        if (p.positive[j])
          Ju.col(j) *= theta[j];
      return Ju;
    }

    // Names the parameter the normal matrix A cannot resolve, if any.
    void
    check_identifiable(const FitProblem &p, const MatrixXd &A)
    {
      const std::size_t k = p.n_params();
      VectorXd          d(k);
      for (std::size_t j = 0; j < k; ++j)
        {
          d[j] = std::sqrt(std::max(0.0, A(j, j)));
          if (!(d[j] > 0))
            throw NotIdentifiable(
              p.names[j],
              "the model does not depend on it at these data points");
        }
      const MatrixXd S =
        d.asDiagonal().inverse() * A * d.asDiagonal().inverse();
      Eigen::SelfAdjointEigenSolver<MatrixXd> eig(S);
      const double lmin = eig.eigenvalues()[0], lmax = eig.eigenvalues()[k - 1];
      if (lmin < 1e-12 * lmax)
        {
          const VectorXd v = eig.eigenvectors().col(0);
          Eigen::Index   j, j2 = -1;
          v.cwiseAbs().maxCoeff(&j);
          double second = 0;
          for (Eigen::Index i = 0; i < v.size(); ++i)
            if (i != j && std::abs(v[i]) > second)
              second = std::abs(v[i]), j2 = i;
          std::ostringstream why;
          why << "the data cannot separate it";
          if (j2 >= 0 && second > 0.1)
            why << " from " << p.names[j2];
          why << " (relative eigenvalue " << lmin / lmax
              << " of the scaled normal matrix)";
          throw NotIdentifiable(p.names[j], why.str());
        }
    }

    std::string
    join(const std::vector<std::string> &names)
    {
      std::string s;
      for (const auto &n : names)
        s += (s.empty() ? "" : ", ") + n;
      return s;
    }

    // The minimisation of sum w r^2 from theta0; returns theta and the
    // iterations.
    VectorXd
    minimise(const FitProblem               &p,
             const std::vector<std::size_t> &idx,
             const std::vector<double>      &w,
             const VectorXd                 &theta0,
             const FitOptions               &o,
             int                            &iterations)
    {
      VectorXd   u = to_u(p, theta0);
      Evaluation e = evaluate(p, idx, w, theta0);
      if (!std::isfinite(e.cost))
        throw FitFailed("fit of " + join(p.names) +
                        ": the model is not finite at the start values");
      const Eigen::Map<const VectorXd> wv(w.data(), w.size());
      double                           lambda = 1e-3;
      iterations                              = 0;
      for (int it = 1; it <= o.max_iterations; ++it)
        {
          iterations = it;
          if (e.cost == 0)
            return to_theta(p, u); // exact data
          const MatrixXd Ju = jacobian_u(p, e.J, to_theta(p, u));
          const MatrixXd A  = Ju.transpose() * wv.asDiagonal() * Ju;
          const VectorXd g =
            Ju.transpose() * (wv.array() * e.r.array()).matrix();
          bool       accepted = false;
          VectorXd   step;
          Evaluation trial;
          if (o.method == FitOptions::Method::gauss_newton)
            {
              step = A.ldlt().solve(g);
              for (int halving = 0; halving < 40 && !accepted; ++halving)
                {
                  trial = evaluate(p, idx, w, to_theta(p, u + step));
                  if (trial.cost <= e.cost)
                    accepted = true;
                  else
                    step *= 0.5;
                }
            }
          else
            {
              for (int tries = 0; tries < 60 && !accepted; ++tries)
                {
                  MatrixXd M = A;
                  for (std::size_t j = 0; j < p.n_params(); ++j)
                    M(j, j) += lambda * std::max(A(j, j), 1e-300);
                  step  = M.ldlt().solve(g);
                  trial = evaluate(p, idx, w, to_theta(p, u + step));
                  if (trial.cost <= e.cost && step.allFinite())
                    {
                      accepted = true;
                      lambda   = std::max(lambda / 3, 1e-12);
                    }
                  else
                    {
                      lambda *= 4;
                    }
                }
            }
          if (!accepted)
            {
              // No step lowers the cost: a minimum to round-off, if the
              // gradient is small there.
              const double scale =
                std::sqrt(e.cost) * std::sqrt(A.diagonal().maxCoeff()) + 1e-300;
              if (g.norm() <= 1e-6 * scale)
                return to_theta(p, u);
              std::ostringstream m;
              m << "fit of " << join(p.names)
                << ": no step lowers the cost after " << it
                << " iterations (cost " << e.cost << ", gradient " << g.norm()
                << ")";
              throw FitFailed(m.str(), to_theta(p, u));
            }
          const double decrease = e.cost - trial.cost;
          u += step;
          const bool small_step =
            step.norm() <= o.step_tolerance * (u.norm() + o.step_tolerance);
          const bool small_decrease = decrease <= o.cost_tolerance * e.cost;
          e                         = std::move(trial);
          if (small_step ||
              (small_decrease && step.norm() <= 1e-6 * (u.norm() + 1e-6)))
            return to_theta(p, u);
        }
      if (!o.throw_at_max_iterations)
        return to_theta(p, u);
      std::ostringstream m;
      m << "fit of " << join(p.names) << ": no convergence in "
        << o.max_iterations << " iterations (cost " << e.cost << ")";
      throw FitFailed(m.str(), to_theta(p, u));
    }

    std::vector<double>
    weights_at(const FitProblem &p, const std::vector<std::size_t> &idx)
    {
      std::vector<double> w(idx.size());
      for (std::size_t k = 0; k < idx.size(); ++k)
        w[k] = p.weight.empty() ? 1.0 : p.weight[idx[k]];
      return w;
    }

    // Covariance, intervals, RMSE and AIC of the least-squares optimum theta.
    FitResult
    summarise(const FitProblem               &p,
              const std::vector<std::size_t> &idx,
              const std::vector<double>      &w,
              const VectorXd                 &theta,
              int                             iterations)
    {
      const std::size_t                n = idx.size(), k = p.n_params();
      const Evaluation                 e = evaluate(p, idx, w, theta);
      const Eigen::Map<const VectorXd> wv(w.data(), w.size());
      const MatrixXd A = e.J.transpose() * wv.asDiagonal() * e.J;
      check_identifiable(p, A);
      FitResult r;
      r.names           = p.names;
      r.theta           = theta;
      r.n               = n;
      r.iterations      = iterations;
      r.rss_weighted    = e.cost;
      r.rmse            = std::sqrt(e.r.squaredNorm() / n);
      r.s2              = e.cost / double(n - k);
      r.aic             = n * std::log(std::max(e.cost, 1e-300) / n) + 2.0 * k;
      r.covariance      = r.s2 * A.ldlt().solve(MatrixXd::Identity(k, k));
      r.t_quantile      = student_t_quantile(0.975, double(n - k));
      r.stderr_         = r.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
      r.lower           = theta - r.t_quantile * r.stderr_;
      r.upper           = theta + r.t_quantile * r.stderr_;
      r.interval_method = "t (linearised covariance)";
      return r;
    }

    void
    require_points(const FitProblem &p, std::size_t n)
    {
      if (n <= p.n_params())
        throw NotIdentifiable(join(p.names),
                              std::to_string(n) + " points for " +
                                std::to_string(p.n_params()) +
                                " parameters: at least " +
                                std::to_string(p.n_params() + 1) + " needed");
    }

    std::vector<std::vector<std::size_t>>
    folds_of(std::size_t n, int folds, unsigned seed)
    {
      std::vector<std::size_t> order(n);
      std::iota(order.begin(), order.end(), 0);
      std::mt19937 rng(seed);
      std::shuffle(order.begin(), order.end(), rng);
      std::vector<std::vector<std::size_t>> out(folds);
      for (std::size_t k = 0; k < n; ++k)
        out[k % folds].push_back(order[k]);
      return out;
    }

    double
    check_loss(const VectorXd &r, double tau)
    {
      double s = 0;
      for (Eigen::Index i = 0; i < r.size(); ++i)
        s += r[i] * (tau - (r[i] < 0 ? 1.0 : 0.0));
      return s;
    }

    // IRLS for the check loss from theta0 (no intervals).
    VectorXd
    quantile_minimise(const FitProblem               &p,
                      double                          tau,
                      const std::vector<std::size_t> &idx,
                      const VectorXd                 &theta0,
                      const QuantileOptions          &o,
                      int                            &iterations,
                      double                         &loss)
    {
      const std::vector<double> ones(idx.size(), 1.0);
      VectorXd                  theta = theta0;
      Evaluation                e     = evaluate(p, idx, ones, theta);
      loss                            = check_loss(e.r, tau);
      const double eps                = 1e-6 * (e.r.cwiseAbs().mean() + 1e-300);
      FitOptions   inner;
      inner.method                  = FitOptions::Method::gauss_newton;
      inner.max_iterations          = 4;
      inner.throw_at_max_iterations = false;
      std::vector<double> history; // the check loss after each reweighting
      for (iterations = 1; iterations <= o.max_iterations; ++iterations)
        {
          std::vector<double> w(idx.size());
          for (std::size_t k = 0; k < idx.size(); ++k)
            w[k] =
              (e.r[k] >= 0 ? tau : 1 - tau) / std::max(std::abs(e.r[k]), eps);
          int      inner_its = 0;
          VectorXd next;
          try
            {
              next = minimise(p, idx, w, theta, inner, inner_its);
            }
          catch (const FitFailed &)
            {
              next = theta; // the reweighted problem is stuck: keep the
                            // iterate, the loss test decides
            }
          const Evaluation en = evaluate(p, idx, ones, next);
          const double     ln = check_loss(en.r, tau);
          if (!(ln <= loss))
            return theta; // no further decrease (IRLS is a descent method up to
                          // eps)
          const bool done = loss - ln <= o.tolerance * loss;
          theta           = next;
          e               = en;
          loss            = ln;
          history.push_back(loss);
          if (done)
            return theta;
        }
      // IRLS converges linearly and can crawl: accept a loss that changed by
      // less than 1e-6 relative over the last 50 reweightings.
      if (history.size() > 50 &&
          history[history.size() - 51] - loss <= 1e-6 * loss)
        return theta;
      throw FitFailed("quantile fit (tau = " + std::to_string(tau) + ") of " +
                      join(p.names) + ": no convergence in " +
                      std::to_string(o.max_iterations) + " reweightings");
    }

    double
    percentile(std::vector<double> v, double q)
    {
      std::sort(v.begin(), v.end());
      const double      pos = q * (v.size() - 1);
      const std::size_t i   = std::size_t(pos);
      const double      f   = pos - i;
      return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v.back();
    }

    // Regularised incomplete beta I_x(a, b) by Lentz's continued fraction.
    double
    incomplete_beta(double a, double b, double x)
    {
      if (x <= 0)
        return 0;
      if (x >= 1)
        return 1;
      const double lbeta = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b);
      const double front =
        std::exp(lbeta + a * std::log(x) + b * std::log1p(-x));
      if (x > (a + 1) / (a + b + 2))
        return 1 - incomplete_beta(b, a, 1 - x);
      const double tiny = 1e-300;
      double       f = 1, c = 1, d = 0;
      for (int i = 0; i <= 400; ++i)
        {
          const int m = i / 2;
          double    num;
          if (i == 0)
            num = 1;
          else if (i % 2 == 0)
            num = m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m));
          else
            num =
              -((a + m) * (a + b + m) * x) / ((a + 2 * m) * (a + 2 * m + 1));
          d = 1 + num * d;
          if (std::abs(d) < tiny)
            d = tiny;
          d = 1 / d;
          c = 1 + num / c;
          if (std::abs(c) < tiny)
            c = tiny;
          const double cd = c * d;
          f *= cd;
          if (std::abs(1 - cd) < 1e-15)
            break;
        }
      return front * (f - 1) / a;
    }

    double
    student_t_cdf(double t, double dof)
    {
      const double x    = dof / (dof + t * t);
      const double tail = 0.5 * incomplete_beta(dof / 2, 0.5, x);
      return t >= 0 ? 1 - tail : tail;
    }

  } // namespace

  double
  student_t_quantile(double prob, double dof)
  {
    if (!(dof >= 1) || !(prob > 0 && prob < 1))
      throw std::invalid_argument("student_t_quantile: bad arguments");
    if (prob < 0.5)
      return -student_t_quantile(1 - prob, dof);
    double lo = 0, hi = 1;
    while (student_t_cdf(hi, dof) < prob)
      hi *= 2;
    for (int i = 0; i < 200 && hi - lo > 1e-13 * hi; ++i)
      {
        const double mid                           = 0.5 * (lo + hi);
        (student_t_cdf(mid, dof) < prob ? lo : hi) = mid;
      }
    return 0.5 * (lo + hi);
  }

  FitResult
  fit_least_squares(const FitProblem               &problem,
                    const FitOptions               &options,
                    const std::vector<std::size_t> &idx0)
  {
    const auto idx = all_points(problem, idx0);
    require_points(problem, idx.size());
    const auto     w          = weights_at(problem, idx);
    int            iterations = 0;
    const VectorXd theta =
      minimise(problem, idx, w, problem.start, options, iterations);
    return summarise(problem, idx, w, theta, iterations);
  }

  double
  cross_validated_rmse(const FitProblem        &problem,
                       int                      folds,
                       unsigned                 seed,
                       const FitOptions        &options,
                       const std::vector<bool> &trainable)
  {
    const auto  parts = folds_of(problem.size(), folds, seed);
    double      sum   = 0;
    std::size_t count = 0;
    for (int f = 0; f < folds; ++f)
      {
        std::vector<std::size_t> train;
        for (int g = 0; g < folds; ++g)
          if (g != f)
            for (const std::size_t i : parts[g])
              if (trainable.empty() || trainable[i])
                train.push_back(i);
        require_points(problem, train.size());
        int              its   = 0;
        const VectorXd   theta = minimise(problem,
                                        train,
                                        weights_at(problem, train),
                                        problem.start,
                                        options,
                                        its);
        const Evaluation e =
          evaluate(problem, parts[f], weights_at(problem, parts[f]), theta);
        sum += e.r.squaredNorm();
        count += parts[f].size();
      }
    return std::sqrt(sum / count);
  }

  FitResult
  fit_quantile(const FitProblem               &problem,
               double                          tau,
               const QuantileOptions          &options,
               const std::vector<std::size_t> &idx0)
  {
    if (!(tau > 0 && tau < 1))
      throw std::invalid_argument("fit_quantile: tau must be in (0, 1)");
    const auto idx = all_points(problem, idx0);
    require_points(problem, idx.size());
    const std::vector<double> ones(idx.size(), 1.0);
    int                       its = 0;
    const VectorXd            start =
      minimise(problem, idx, ones, problem.start, FitOptions{}, its);
    int      iterations = 0;
    double   loss       = 0;
    VectorXd theta =
      quantile_minimise(problem, tau, idx, start, options, iterations, loss);
    for (const VectorXd &other : options.extra_starts)
      {
        if (other.size() != VectorXd::Index(problem.n_params()))
          throw std::invalid_argument(
            "fit_quantile: a start has the wrong number of parameters");
        try
          {
            int            its_other  = 0;
            double         loss_other = 0;
            const VectorXd t          = quantile_minimise(
              problem, tau, idx, other, options, its_other, loss_other);
            if (loss_other < loss)
              theta = t, loss = loss_other, iterations = its_other;
          }
        catch (const FitFailed &)
          {
            // this start did not converge; the others stand
          }
      }

    const std::size_t n = idx.size(), k = problem.n_params();
    const Evaluation  e = evaluate(problem, idx, ones, theta);
    check_identifiable(problem, e.J.transpose() * e.J);
    FitResult r;
    r.names          = problem.names;
    r.theta          = theta;
    r.n              = n;
    r.tau            = tau;
    r.iterations     = iterations;
    r.check_loss     = loss;
    r.rmse           = std::sqrt(e.r.squaredNorm() / n);
    r.aic            = 2.0 * n * std::log(std::max(loss, 1e-300) / n) + 2.0 * k;
    r.fraction_below = double((e.r.array() < 0).count()) / n;
    r.stderr_        = VectorXd::Constant(k, NAN);
    r.lower = r.upper = r.stderr_;
    r.covariance      = MatrixXd::Constant(k, k, NAN);
    r.interval_method = "none";
    if (options.bootstrap > 0)
      {
        std::mt19937                               rng(options.seed);
        std::uniform_int_distribution<std::size_t> pick(0, n - 1);
        std::vector<VectorXd>                      reps;
        QuantileOptions                            inner = options;
        inner.bootstrap                                  = 0;
        inner.tolerance =
          std::max(options.tolerance,
                   1e-6); // replicates need no more for percentiles
        for (int b = 0; b < options.bootstrap; ++b)
          {
            std::vector<std::size_t> sample(n);
            for (auto &s : sample)
              s = idx[pick(rng)];
            try
              {
                int    it = 0;
                double l  = 0;
                reps.push_back(
                  quantile_minimise(problem, tau, sample, theta, inner, it, l));
              }
            catch (const std::exception &)
              {
                // a replicate that failed is left out; the count is reported
              }
          }
        if (reps.size() >= std::size_t(0.9 * options.bootstrap))
          {
            MatrixXd R(reps.size(), k);
            for (std::size_t b = 0; b < reps.size(); ++b)
              R.row(b) = reps[b].transpose();
            const VectorXd mean = R.colwise().mean();
            r.covariance        = (R.rowwise() - mean.transpose()).transpose() *
                           (R.rowwise() - mean.transpose()) /
                           double(reps.size() - 1);
            for (std::size_t j = 0; j < k; ++j)
              {
                std::vector<double> col(reps.size());
                for (std::size_t b = 0; b < reps.size(); ++b)
                  col[b] = R(b, j);
                r.lower[j]   = percentile(col, 0.025);
                r.upper[j]   = percentile(col, 0.975);
                r.stderr_[j] = std::sqrt(r.covariance(j, j));
              }
          }
        r.interval_method = "pairs bootstrap (" + std::to_string(reps.size()) +
                            " of " + std::to_string(options.bootstrap) +
                            " replicates converged)";
      }
    return r;
  }

  double
  cross_validated_check_loss(const FitProblem &problem,
                             double            tau,
                             int               folds,
                             unsigned          seed)
  {
    const auto      parts = folds_of(problem.size(), folds, seed);
    QuantileOptions o;
    o.bootstrap       = 0;
    double      sum   = 0;
    std::size_t count = 0;
    for (int f = 0; f < folds; ++f)
      {
        std::vector<std::size_t> train;
        for (int g = 0; g < folds; ++g)
          if (g != f)
            train.insert(train.end(), parts[g].begin(), parts[g].end());
        const FitResult  fit = fit_quantile(problem, tau, o, train);
        const Evaluation e   = evaluate(problem,
                                      parts[f],
                                      std::vector<double>(parts[f].size(), 1.0),
                                      fit.theta);
        sum += check_loss(e.r, tau);
        count += parts[f].size();
      }
    return sum / count;
  }

} // namespace shearband::calibration
