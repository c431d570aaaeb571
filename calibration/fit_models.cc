#include "calibration/fit_models.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace shearband::calibration
{
  namespace
  {

    using Eigen::MatrixXd;
    using Eigen::VectorXd;

    std::size_t
    yield_params(YieldForm form)
    {
      return form == YieldForm::constant ? 1 :
             form == YieldForm::linear   ? 2 :
                                           3;
    }

    std::vector<std::string>
    yield_names(YieldForm form)
    {
      switch (form)
        {
          case YieldForm::constant:
            return {"mu_max"};
          case YieldForm::linear:
            return {"mu_max", "mu_max_slope"};
          case YieldForm::exponential:
            return {"mu_max", "mu_max_delta", "p_0"};
        }
      return {};
    }
    std::vector<bool>
    yield_positive(YieldForm form)
    {
      switch (form)
        {
          case YieldForm::constant:
            return {true};
          case YieldForm::linear:
            return {true, false};
          case YieldForm::exponential:
            return {true, false, true};
        }
      return {};
    }

    // mu_max(p) and d mu_max / d theta (written to grad[0 .. yield_params)).
    double
    yield_value(YieldForm form, const VectorXd &t, double p, double *grad)
    {
      switch (form)
        {
          case YieldForm::constant:
            grad[0] = 1;
            return t[0];
          case YieldForm::linear:
            grad[0] = 1;
            grad[1] = p;
            return t[0] + t[1] * p;
          case YieldForm::exponential:
            {
              const double e = std::exp(-p / t[2]);
              grad[0]        = 1;
              grad[1]        = e;
              grad[2]        = t[1] * e * p / (t[2] * t[2]);
              return t[0] + t[1] * e;
            }
        }
      return NAN;
    }

    law::YieldSurface
    yield_surface(YieldForm form, const VectorXd &t)
    {
      law::YieldSurface y;
      y.mu_max = t[0];
      if (form == YieldForm::linear)
        {
          y.form  = law::YieldSurface::Form::linear;
          y.slope = t[1];
        }
      else if (form == YieldForm::exponential)
        {
          y.form  = law::YieldSurface::Form::exponential;
          y.delta = t[1];
          y.p_0   = t[2];
        }
      return y;
    }

    double
    quantile_of(std::vector<double> v, double q)
    {
      if (v.empty())
        return NAN;
      std::sort(v.begin(), v.end());
      return v[std::size_t(q * (v.size() - 1))];
    }

    std::vector<double>
    log_grid(double lo, double hi, int n)
    {
      std::vector<double> g;
      if (!(lo > 0) || !(hi > lo))
        return {lo > 0 ? lo : (hi > 0 ? hi : 1.0)};
      for (int k = 0; k < n; ++k)
        g.push_back(lo * std::pow(hi / lo, double(k) / (n - 1)));
      return g;
    }

    // Weighted linear least squares on basis columns B: coefficients and the
    // cost.
    std::pair<VectorXd, double>
    linear_fit(const MatrixXd            &B,
               const std::vector<double> &y,
               const std::vector<double> &w)
    {
      const Eigen::Map<const VectorXd> yv(y.data(), y.size()),
        wv(w.data(), w.size());
      const MatrixXd A = B.transpose() * wv.asDiagonal() * B;
      const VectorXd c = A.completeOrthogonalDecomposition().solve(
        B.transpose() * (wv.array() * yv.array()).matrix());
      const VectorXd r = yv - B * c;
      return {c, (wv.array() * r.array().square()).sum()};
    }

    // The stretched-exponential shape 1 - exp(-(g/g0)^alpha) and its
    // derivatives in g0, alpha.
    double
    stretched(double g, double g0, double alpha, double *d_g0, double *d_alpha)
    {
      if (!(g > 0))
        {
          *d_g0 = *d_alpha = 0;
          return 0;
        }
      const double x = g / g0, s = std::pow(x, alpha), e = std::exp(-s);
      *d_g0    = e * s * (-alpha / g0);
      *d_alpha = e * s * std::log(x);
      return 1 - e;
    }

    // Yield-surface basis columns times a rate shape E (all ones for mu_max(p)
    // alone).
    MatrixXd
    yield_basis(YieldForm form, const FitData &d, const VectorXd &E, double p0)
    {
      const std::size_t n = d.size();
      MatrixXd          B(n, form == YieldForm::constant ? 1 : 2);
      for (std::size_t i = 0; i < n; ++i)
        {
          B(i, 0) = E[i];
          if (form == YieldForm::linear)
            B(i, 1) = E[i] * d.p[i];
          if (form == YieldForm::exponential)
            B(i, 1) = E[i] * std::exp(-d.p[i] / p0);
        }
      return B;
    }

    std::vector<double>
    p0_grid(YieldForm form, const FitData &d)
    {
      if (form != YieldForm::exponential)
        return {NAN};
      const double m = quantile_of(d.p, 0.5);
      return {0.1 * m, 0.3 * m, m, 3 * m};
    }

    // Start of mu_max(p) E on the grid of p_0 (for a given shape E): theta of
    // the yield part, cost.
    std::pair<VectorXd, double>
    yield_start(YieldForm                  form,
                const FitData             &d,
                const VectorXd            &E,
                const std::vector<double> &y,
                const std::vector<double> &w)
    {
      VectorXd best;
      double   best_cost = std::numeric_limits<double>::infinity();
      for (double p0 : p0_grid(form, d))
        {
          const auto [c, cost] = linear_fit(yield_basis(form, d, E, p0), y, w);
          if (!(cost < best_cost))
            continue;
          VectorXd t(yield_params(form));
          t[0] = c[0];
          if (form == YieldForm::linear)
            t[1] = c[1];
          if (form == YieldForm::exponential)
            t[1] = c[1], t[2] = p0;
          best      = t;
          best_cost = cost;
        }
      // mu_max is fitted on log mu_max: a positive start.
      const double scale = std::abs(quantile_of(y, 0.5)) + 1e-3;
      if (!(best[0] > 0))
        best[0] = scale;
      if (form == YieldForm::exponential && best[1] == 0)
        best[1] = 1e-3 * scale;
      return {best, best_cost};
    }

    std::vector<double>
    positive_rates(const FitData &d)
    {
      std::vector<double> g;
      for (double x : d.gamma_dot)
        if (x > 0)
          g.push_back(x);
      return g;
    }

  } // namespace

  std::string
  form_name(YieldForm f)
  {
    return f == YieldForm::constant ? "constant" :
           f == YieldForm::linear   ? "linear" :
                                      "exponential";
  }

  FitProblem
  ModelSpec::problem(const std::vector<double> &y,
                     const std::vector<double> &w) const
  {
    FitProblem p;
    p.names    = names;
    p.positive = positive;
    p.y        = y;
    p.weight   = w;
    p.model    = f;
    p.start    = start(y, w);
    return p;
  }

  std::vector<Eigen::VectorXd>
  nested_yield_starts(const FitResult           &constant,
                      const FitResult           &linear,
                      const std::vector<double> &p)
  {
    std::vector<Eigen::VectorXd> starts;
    if (p.empty())
      return starts;
    const double p_max = *std::max_element(p.begin(), p.end());
    const double p_mid = quantile_of(p, 0.5);
    if (constant.theta.size() == 1 && p_mid > 0)
      for (const double sign : {-1.0, 1.0})
        starts.push_back(Eigen::Vector3d(constant.theta[0],
                                         sign * 1e-3 * constant.theta[0],
                                         p_mid));
    if (linear.theta.size() == 2 && p_max > 0)
      for (const double reach : {3.0, 10.0})
        {
          const double p_0 = reach * p_max, delta = -linear.theta[1] * p_0;
          const double mu_max = linear.theta[0] - delta;
          if (mu_max > 0)
            starts.push_back(Eigen::Vector3d(mu_max, delta, p_0));
        }
    return starts;
  }

  ModelSpec
  yield_surface_model(const FitData     &data,
                      YieldForm          form,
                      const std::string &model)
  {
    ModelSpec m;
    m.model          = model;
    m.form           = form_name(form);
    m.names          = yield_names(form);
    m.positive       = yield_positive(form);
    const FitData *d = &data;
    m.f              = [d, form](const VectorXd                 &t,
                    const std::vector<std::size_t> &idx,
                    VectorXd                       &f,
                    MatrixXd                       &J) {
      double g[3];
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          f[k] = yield_value(form, t, d->p[idx[k]], g);
          for (Eigen::Index j = 0; j < t.size(); ++j)
            J(k, j) = g[j];
        }
    };
    m.start = [d, form](const std::vector<double> &y,
                        const std::vector<double> &w) {
      return yield_start(form, *d, VectorXd::Ones(d->size()), y, w).first;
    };
    m.to_law = [form](const VectorXd &t) -> law::Law {
      return law::RateIndependent{yield_surface(form, t)};
    };
    return m;
  }

  ModelSpec
  lower_bound_model(const FitData &data)
  {
    ModelSpec m;
    m.model          = "lower_bound";
    m.form           = "constant";
    m.names          = {"a_max", "gamma_dot_0", "alpha"};
    m.positive       = {true, true, true};
    const FitData *d = &data;
    m.f              = [d](const VectorXd                 &t,
              const std::vector<std::size_t> &idx,
              VectorXd                       &f,
              MatrixXd                       &J) {
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          double       dg0, dal;
          const double E =
            stretched(d->gamma_dot[idx[k]], t[1], t[2], &dg0, &dal);
          f[k]    = t[0] * E;
          J(k, 0) = E;
          J(k, 1) = t[0] * dg0;
          J(k, 2) = t[0] * dal;
        }
    };
    m.start = [d](const std::vector<double> &y, const std::vector<double> &w) {
      const auto g = positive_rates(*d);
      VectorXd   best(3);
      double     best_cost = std::numeric_limits<double>::infinity();
      for (double g0 : log_grid(quantile_of(g, 0.05), quantile_of(g, 0.95), 9))
        for (double alpha : {0.25, 0.5, 0.75, 1.0, 1.5})
          {
            VectorXd E(d->size());
            double   dd, da;
            for (std::size_t i = 0; i < d->size(); ++i)
              E[i] = stretched(d->gamma_dot[i], g0, alpha, &dd, &da);
            const auto [c, cost] = linear_fit(E, y, w);
            if (cost < best_cost && c[0] > 0)
              best_cost = cost,
              best      = VectorXd(Eigen::Vector3d(c[0], g0, alpha));
          }
      if (!std::isfinite(best_cost))
        best =
          Eigen::Vector3d(quantile_of(y, 0.9) + 1e-3, quantile_of(g, 0.5), 0.5);
      return best;
    };
    m.to_law = [](const VectorXd &t) -> law::Law {
      law::StretchedExponential l;
      l.mu_max.mu_max = t[0];
      l.gamma_dot_0   = t[1];
      l.alpha         = t[2];
      return l;
    };
    return m;
  }

  ModelSpec
  stretched_exponential_model(const FitData &data, YieldForm form)
  {
    ModelSpec m;
    m.model    = "stretched_exponential";
    m.form     = form_name(form);
    m.names    = yield_names(form);
    m.positive = yield_positive(form);
    m.names.insert(m.names.end(), {"gamma_dot_0", "alpha"});
    m.positive.insert(m.positive.end(), {true, true});
    const std::size_t ny = yield_params(form);
    const FitData    *d  = &data;
    m.f                  = [d, form, ny](const VectorXd                 &t,
                        const std::vector<std::size_t> &idx,
                        VectorXd                       &f,
                        MatrixXd                       &J) {
      double g[3];
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          const std::size_t i = idx[k];
          const double      M = yield_value(form, t, d->p[i], g);
          double            dg0, dal;
          const double      E =
            stretched(d->gamma_dot[i], t[ny], t[ny + 1], &dg0, &dal);
          f[k] = M * E;
          for (std::size_t j = 0; j < ny; ++j)
            J(k, j) = g[j] * E;
          J(k, ny)     = M * dg0;
          J(k, ny + 1) = M * dal;
        }
    };
    m.start = [d, form, ny](const std::vector<double> &y,
                            const std::vector<double> &w) {
      const auto g = positive_rates(*d);
      VectorXd   best;
      double     best_cost = std::numeric_limits<double>::infinity();
      for (double g0 : log_grid(quantile_of(g, 0.05), quantile_of(g, 0.95), 9))
        for (double alpha : {0.25, 0.5, 0.75, 1.0, 1.5})
          {
            VectorXd E(d->size());
            double   dd, da;
            for (std::size_t i = 0; i < d->size(); ++i)
              E[i] = stretched(d->gamma_dot[i], g0, alpha, &dd, &da);
            const auto [ty, cost] = yield_start(form, *d, E, y, w);
            if (!(cost < best_cost))
              continue;
            best_cost = cost;
            best.resize(ny + 2);
            best.head(ny) = ty;
            best[ny]      = g0;
            best[ny + 1]  = alpha;
          }
      return best;
    };
    m.to_law = [form, ny](const VectorXd &t) -> law::Law {
      law::StretchedExponential l;
      l.mu_max      = yield_surface(form, t.head(ny));
      l.gamma_dot_0 = t[ny];
      l.alpha       = t[ny + 1];
      return l;
    };
    return m;
  }

  ModelSpec
  mu_of_I_model(const FitData &data)
  {
    ModelSpec m;
    m.model          = "mu_of_I";
    m.names          = {"mu_s", "mu_2", "I_0"};
    m.positive       = {true, false, true};
    const FitData *d = &data;
    m.f              = [d](const VectorXd                 &t,
              const std::vector<std::size_t> &idx,
              VectorXd                       &f,
              MatrixXd                       &J) {
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          const double I = d->I[idx[k]];
          // h = 1 / (1 + I_0 / I) = I / (I + I_0)
          const double h = I > 0 ? I / (I + t[2]) : 0.0;
          f[k]           = t[0] + (t[1] - t[0]) * h;
          J(k, 0)        = 1 - h;
          J(k, 1)        = h;
          J(k, 2) =
            I > 0 ? -(t[1] - t[0]) * I / ((I + t[2]) * (I + t[2])) : 0.0;
        }
    };
    m.start = [d](const std::vector<double> &y, const std::vector<double> &w) {
      std::vector<double> Ipos;
      for (double I : d->I)
        if (I > 0)
          Ipos.push_back(I);
      VectorXd best(3);
      double   best_cost = std::numeric_limits<double>::infinity();
      for (double I0 :
           log_grid(quantile_of(Ipos, 0.02), 10 * quantile_of(Ipos, 0.98), 12))
        {
          MatrixXd B(d->size(), 2);
          for (std::size_t i = 0; i < d->size(); ++i)
            {
              const double h = d->I[i] > 0 ? d->I[i] / (d->I[i] + I0) : 0.0;
              B(i, 0)        = 1 - h;
              B(i, 1)        = h;
            }
          const auto [c, cost] = linear_fit(B, y, w);
          if (cost < best_cost)
            best_cost = cost,
            best      = Eigen::Vector3d(std::max(c[0], 1e-3), c[1], I0);
        }
      return best;
    };
    const double dd = data.d, rho = data.rho_p;
    m.to_law = [dd, rho](const VectorXd &t) -> law::Law {
      return law::MuOfI{t[0], t[1], t[2], dd, rho};
    };
    return m;
  }

  ModelSpec
  power_law_model(const FitData &data)
  {
    ModelSpec m;
    m.model    = "power_law";
    m.names    = {"mu_ref", "n"};
    m.positive = {true, true};
    // gamma_dot_ref: the geometric mean rate, so that mu_ref and n are nearly
    // uncorrelated.
    double      s = 0;
    std::size_t c = 0;
    for (double g : data.gamma_dot)
      if (g > 0)
        s += std::log(g), ++c;
    const double   gref = c ? std::exp(s / c) : 1.0;
    const FitData *d    = &data;
    m.f                 = [d, gref](const VectorXd                 &t,
                    const std::vector<std::size_t> &idx,
                    VectorXd                       &f,
                    MatrixXd                       &J) {
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          const double g = d->gamma_dot[idx[k]];
          if (!(g > 0))
            {
              f[k]    = 0;
              J(k, 0) = J(k, 1) = 0;
              continue;
            }
          const double x = std::pow(g / gref, t[1]);
          f[k]           = t[0] * x;
          J(k, 0)        = x;
          J(k, 1)        = t[0] * x * std::log(g / gref);
        }
    };
    m.start = [d, gref](const std::vector<double> &y,
                        const std::vector<double> &) {
      // ln mu = ln mu_ref + n ln(g / gref) on the bins with mu > 0 and g > 0.
      double      sx = 0, sy = 0, sxx = 0, sxy = 0;
      std::size_t n = 0;
      for (std::size_t i = 0; i < d->size(); ++i)
        if (d->gamma_dot[i] > 0 && y[i] > 0)
          {
            const double x = std::log(d->gamma_dot[i] / gref),
                         v = std::log(y[i]);
            sx += x, sy += v, sxx += x * x, sxy += x * v, ++n;
          }
      double slope = n > 1 ? (n * sxy - sx * sy) / (n * sxx - sx * sx) : 0.1;
      if (!(slope > 0) || !std::isfinite(slope))
        slope = 0.05;
      const double mu_ref = n ? std::exp((sy - slope * sx) / n) : 0.1;
      return VectorXd(Eigen::Vector2d(mu_ref, slope));
    };
    m.to_law = [gref](const VectorXd &t) -> law::Law {
      return law::PowerLaw{t[0], gref, t[1]};
    };
    m.form = "";
    return m;
  }

  ModelSpec
  local_limit_model(const FitData &data)
  {
    ModelSpec m;
    m.model          = "nonlocal_fluidity";
    m.form           = "local_limit";
    m.names          = {"mu_s", "b"};
    m.positive       = {true, true};
    const FitData *d = &data;
    m.f              = [d](const VectorXd                 &t,
              const std::vector<std::size_t> &idx,
              VectorXd                       &f,
              MatrixXd                       &J) {
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          const double I = d->I[idx[k]];
          f[k]           = t[0] + t[1] * I;
          J(k, 0)        = 1;
          J(k, 1)        = I;
        }
    };
    m.start = [d](const std::vector<double> &y, const std::vector<double> &w) {
      // Linear in (mu_s, b): the exact solution, kept positive for the log
      // parametrisation.
      MatrixXd B(d->size(), 2);
      for (std::size_t i = 0; i < d->size(); ++i)
        B(i, 0) = 1, B(i, 1) = d->I[i];
      const VectorXd c     = linear_fit(B, y, w).first;
      const double   scale = std::abs(quantile_of(y, 0.5)) + 1e-3;
      return VectorXd(
        Eigen::Vector2d(c[0] > 0 ? c[0] : scale, c[1] > 0 ? c[1] : 1e-3));
    };
    const double dd = data.d, rho = data.rho_p;
    m.to_law = [dd, rho](const VectorXd &t) -> law::Law {
      return law::NonlocalFluidity{t[0], t[1], 0.0, dd, rho};
    };
    return m;
  }

  // The fluidity equation xi^2 lap g = g - g_loc times |mu - mu_s| / g (the
  // form the solver uses, regular at mu = mu_s where xi diverges; per unit g
  // because g spans decades between the band and the creeping zone):
  //   f = |mu - mu_s| (1 - g_loc(mu, p) / g) - A^2 d^2 lap g / g,  to be 0 at
  //   every bin.
  // For mu > mu_s, |mu - mu_s| g_loc = sqrt(p / rho_p) (mu - mu_s)^2 / (b d
  // mu).
  ModelSpec
  fluidity_model(const FluidityData &data)
  {
    ModelSpec m;
    m.model               = "nonlocal_fluidity";
    m.names               = {"mu_s", "b", "A"};
    m.positive            = {true, true, true};
    const FluidityData *d = &data;
    m.f                   = [d](const VectorXd                 &t,
              const std::vector<std::size_t> &idx,
              VectorXd                       &f,
              MatrixXd                       &J) {
      const law::NonlocalFluidity law{t[0], t[1], t[2], d->d, d->rho_p};
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          const std::size_t i  = idx[k];
          const double      mu = d->mu[i], g = d->g[i],
                       distance  = std::abs(mu - t[0]);
          const double g_loc     = law.g_loc(mu, d->p[i]).value,
                       curvature = d->d * d->d * d->laplacian[i] / g;
          f[k] = distance * (1 - g_loc / g) - t[2] * t[2] * curvature;
          // d g_loc / d mu_s = -sqrt(p / rho_p) / (b d mu), d g_loc / d b =
          // -g_loc / b (mu > mu_s)
          const double c = std::sqrt(d->p[i] / d->rho_p) / (t[1] * d->d * mu);
          J(k, 0) = mu > t[0] ? -(1 - g_loc / g) + distance * c / g : 1.0;
          J(k, 1) = mu > t[0] ? distance * g_loc / (g * t[1]) : 0.0;
          J(k, 2) = -2 * t[2] * curvature;
        }
    };
    m.start = [d](const std::vector<double> &, const std::vector<double> &w) {
      // For a given mu_s the equation is linear in (1/b, A^2):
      //   |mu - mu_s| = (1/b) |mu - mu_s| sqrt(p / rho_p) (1 - mu_s / mu)+ / (d
      //   g) + A^2 d^2 lap g / g.
      // Solved exactly on a grid of mu_s (quantiles of the measured mu); the
      // best point with both coefficients positive starts LM.
      VectorXd best;
      double   best_cost    = std::numeric_limits<double>::infinity(),
             a2_at_best_any = NAN, any_cost = best_cost;
      double inv_b_at_best_any = NAN;
      for (int q = 1; q < 20; ++q)
        {
          const double mu_s = quantile_of(d->mu, 0.05 * q);
          if (!(mu_s > 0))
            continue;
          MatrixXd            B(d->size(), 2);
          std::vector<double> y(d->size());
          for (std::size_t i = 0; i < d->size(); ++i)
            {
              const double mu = d->mu[i], distance = std::abs(mu - mu_s);
              y[i]    = distance;
              B(i, 0) = mu > mu_s ? distance * std::sqrt(d->p[i] / d->rho_p) *
                                      (1 - mu_s / mu) / (d->d * d->g[i]) :
                                    0.0;
              B(i, 1) = d->d * d->d * d->laplacian[i] / d->g[i];
            }
          const auto [c, cost] = linear_fit(B, y, w);
          if (cost < any_cost)
            any_cost = cost, inv_b_at_best_any = c[0], a2_at_best_any = c[1];
          if (!(c[0] > 0 && c[1] > 0 && cost < best_cost))
            continue;
          best_cost = cost;
          best      = Eigen::Vector3d(mu_s, 1 / c[0], std::sqrt(c[1]));
        }
      if (!std::isfinite(best_cost))
        {
          std::ostringstream m;
          m << "at no mu_s between the 5th and 95th percentile of mu are both 1/b and A^2 of the fluidity equation "
               "positive (at the best mu_s: 1/b = "
            << inv_b_at_best_any << ", A^2 = " << a2_at_best_any
            << "): the curvature of g = gamma_dot / mu does not follow xi^2 lap g = g - g_loc";
          throw NotIdentifiable(a2_at_best_any > 0 ? "b" : "A", m.str());
        }
      return best;
    };
    const double dd = data.d, rho = data.rho_p;
    m.to_law = [dd, rho](const VectorXd &t) -> law::Law {
      return law::NonlocalFluidity{t[0], t[1], t[2], dd, rho};
    };
    return m;
  }

} // namespace shearband::calibration
