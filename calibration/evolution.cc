#include "calibration/evolution.h"

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace shearband::calibration
{

  TransientData
  TransientData::from_strain(const std::vector<double> &gamma,
                             const std::vector<double> &a,
                             const std::vector<double> &a_stderr)
  {
    TransientData d;
    d.t = gamma;
    d.gamma_dot.assign(gamma.size(), 1.0);
    d.a        = a;
    d.a_stderr = a_stderr;
    return d;
  }

  void
  TransientData::check() const
  {
    const std::size_t n = t.size();
    if (gamma_dot.size() != n || a.size() != n ||
        (!a_stderr.empty() && a_stderr.size() != n))
      throw std::invalid_argument(
        "transient windows: time, strain_rate, anisotropy (and anisotropy_stderr) must "
        "have the same length");
    for (std::size_t k = 0; k < n; ++k)
      {
        if (!std::isfinite(t[k]) || !std::isfinite(gamma_dot[k]) ||
            !std::isfinite(a[k]))
          throw std::invalid_argument("transient windows: window " +
                                      std::to_string(k) + " is not finite");
        if (t[k] < 0 || (k > 0 && !(t[k] > t[k - 1])))
          throw std::invalid_argument(
            "transient windows: times must be >= 0 and increasing (window " +
            std::to_string(k) + ")");
        if (gamma_dot[k] < 0)
          throw std::invalid_argument(
            "transient windows: strain rate < 0 in window " +
            std::to_string(k));
        if (!a_stderr.empty() && !(a_stderr[k] > 0))
          throw std::invalid_argument(
            "transient windows: anisotropy_stderr must be > 0 (window " +
            std::to_string(k) + ")");
      }
  }

  std::vector<double>
  TransientData::accumulated_strain() const
  {
    std::vector<double> g(t.size());
    double              acc = t.empty() ?
                                0 :
                                gamma_dot[0] * t[0]; // constant rate before the first window
    for (std::size_t k = 0; k < t.size(); ++k)
      {
        if (k > 0)
          acc += 0.5 * (gamma_dot[k] + gamma_dot[k - 1]) * (t[k] - t[k - 1]);
        g[k] = acc;
      }
    return g;
  }

  namespace
  {

    // The law in the strain Gamma as the independent variable, da/dGamma =
    // beta (a_ss - a): constant coefficients, whatever the rate history. In
    // the time, da/dt = gamma_dot(t) beta (a_ss - a), the coefficient follows
    // the windows' rates (kinks at every window), and a large beta made CVODES
    // fail.
    struct OdeData
    {
      EvolutionParameters p;
    };

    int
    rhs(realtype, N_Vector y, N_Vector ydot, void *user)
    {
      const auto *d     = static_cast<const OdeData *>(user);
      NV_Ith_S(ydot, 0) = d->p.beta * (d->p.a_ss - NV_Ith_S(y, 0));
      return 0;
    }

    // s_j' = (df/da) s_j + df/dp_j, p = (beta, a_ss, a_0).
    int
    sensitivity_rhs(int ns,
                    realtype,
                    N_Vector y,
                    N_Vector,
                    N_Vector *yS,
                    N_Vector *ySdot,
                    void     *user,
                    N_Vector,
                    N_Vector)
    {
      const auto  *d       = static_cast<const OdeData *>(user);
      const double a       = NV_Ith_S(y, 0);
      const double dfda    = -d->p.beta;
      const double dfdp[3] = {d->p.a_ss - a, d->p.beta, 0.0};
      for (int j = 0; j < ns; ++j)
        NV_Ith_S(ySdot[j], 0) = dfda * NV_Ith_S(yS[j], 0) + dfdp[j];
      return 0;
    }

    void
    check_flag(int flag, const char *call)
    {
      if (flag < 0)
        throw std::runtime_error(std::string("CVODES: ") + call +
                                 " failed with flag " + std::to_string(flag));
    }

    // RAII for the SUNDIALS objects of one integration.
    struct Cvodes
    {
      SUNContext      ctx = nullptr;
      void           *mem = nullptr;
      N_Vector        y   = nullptr;
      N_Vector       *yS  = nullptr;
      SUNMatrix       A   = nullptr;
      SUNLinearSolver LS  = nullptr;
      int             ns  = 0;
      Cvodes()
      {
        check_flag(SUNContext_Create(nullptr, &ctx), "SUNContext_Create");
      }
      ~Cvodes()
      {
        if (yS)
          N_VDestroyVectorArray(yS, ns);
        if (mem)
          CVodeFree(&mem);
        if (LS)
          SUNLinSolFree(LS);
        if (A)
          SUNMatDestroy(A);
        if (y)
          N_VDestroy(y);
        if (ctx)
          SUNContext_Free(&ctx);
      }
    };

  } // namespace

  EvolutionSolution
  integrate_evolution(const TransientData       &data,
                      const EvolutionParameters &p,
                      bool                       sensitivities,
                      const EvolutionTolerances &tol)
  {
    data.check();
    if (!(std::isfinite(p.beta) && p.beta >= 0 && std::isfinite(p.a_ss) &&
          std::isfinite(p.a_0)))
      throw std::invalid_argument(
        "evolution law: beta must be finite and >= 0, a_ss and a_0 finite");
    const std::vector<double> gamma = data.accumulated_strain();
    OdeData                   ode{p};
    Cvodes                    s;
    s.y              = N_VNew_Serial(1, s.ctx);
    NV_Ith_S(s.y, 0) = p.a_0;
    s.mem            = CVodeCreate(CV_BDF, s.ctx);
    if (!s.mem)
      throw std::runtime_error("CVODES: CVodeCreate failed");
    check_flag(CVodeInit(s.mem, rhs, 0.0, s.y), "CVodeInit");
    check_flag(CVodeSStolerances(s.mem, tol.relative, tol.absolute),
               "CVodeSStolerances");
    check_flag(CVodeSetUserData(s.mem, &ode), "CVodeSetUserData");
    check_flag(CVodeSetMaxNumSteps(s.mem, 100000), "CVodeSetMaxNumSteps");
    s.A  = SUNDenseMatrix(1, 1, s.ctx);
    s.LS = SUNLinSol_Dense(s.y, s.A, s.ctx);
    check_flag(CVodeSetLinearSolver(s.mem, s.LS, s.A), "CVodeSetLinearSolver");
    if (sensitivities)
      {
        s.ns = 3;
        s.yS = N_VCloneVectorArray(3, s.y);
        for (int j = 0; j < 3; ++j)
          NV_Ith_S(s.yS[j], 0) = (j == 2 ? 1.0 : 0.0); // d a(0) / d a_0 = 1
        check_flag(
          CVodeSensInit(s.mem, 3, CV_SIMULTANEOUS, sensitivity_rhs, s.yS),
          "CVodeSensInit");
        const double abs_s[3] = {tol.absolute, tol.absolute, tol.absolute};
        check_flag(CVodeSensSStolerances(s.mem,
                                         tol.relative,
                                         const_cast<double *>(abs_s)),
                   "CVodeSensSStolerances");
        check_flag(CVodeSetSensErrCon(s.mem, SUNTRUE), "CVodeSetSensErrCon");
      }

    EvolutionSolution out;
    const std::size_t n = data.size();
    out.a.resize(n);
    if (sensitivities)
      out.sensitivity.resize(n, 3);
    // A start-up over before the first window with strain: exp(-beta Gamma) <
    // 1e-304 there, so a = a_ss to the last bit from that window on, which is
    // what the integration would give (CVODES cannot start with a first step
    // of 1 / beta below the resolution of the strain).
    double first = 0;
    for (const double g : gamma)
      if (g > 0)
        {
          first = g;
          break;
        }
    if (first > 0 && p.beta * first > 700)
      {
        for (std::size_t k = 0; k < n; ++k)
          {
            const bool started = gamma[k] > 0;
            out.a[k]           = started ? p.a_ss : p.a_0;
            if (sensitivities)
              out.sensitivity.row(k) << 0.0, started ? 1.0 : 0.0,
                started ? 0.0 : 1.0;
          }
        return out;
      }
    double t = 0; // the strain reached
    for (std::size_t k = 0; k < n; ++k)
      {
        const double tk = gamma[k];
        if (tk > t)
          {
            const int flag = CVode(s.mem, tk, s.y, &t, CV_NORMAL);
            if (flag < 0)
              {
                std::ostringstream m;
                m << "CVODES: CVode failed with flag " << flag
                  << " at the strain " << t << " of " << tk << " (beta "
                  << p.beta << ", a_ss " << p.a_ss << ", a_0 " << p.a_0 << ")";
                throw std::runtime_error(m.str());
              }
          }
        out.a[k] = NV_Ith_S(s.y, 0);
        if (sensitivities)
          {
            if (tk > 0)
              check_flag(CVodeGetSens(s.mem, &t, s.yS), "CVodeGetSens");
            for (int j = 0; j < 3; ++j)
              out.sensitivity(k, j) = NV_Ith_S(s.yS[j], 0);
          }
      }
    long steps = 0;
    if (n > 0 && gamma.back() > 0)
      check_flag(CVodeGetNumSteps(s.mem, &steps), "CVodeGetNumSteps");
    out.steps = steps;
    return out;
  }

  std::vector<double>
  evolution_closed_form(const TransientData &data, const EvolutionParameters &p)
  {
    const auto          gamma = data.accumulated_strain();
    std::vector<double> a(gamma.size());
    for (std::size_t k = 0; k < a.size(); ++k)
      a[k] = p.a_ss + (p.a_0 - p.a_ss) * std::exp(-p.beta * gamma[k]);
    return a;
  }

  FitResult
  fit_evolution(const TransientData &data)
  {
    data.check();
    const std::size_t n = data.size();
    if (n < 4)
      throw NotIdentifiable(
        "beta",
        std::to_string(n) +
          " time windows: at least 4 are needed for beta, a_ss, a_0");
    const auto gamma = data.accumulated_strain();
    if (!(gamma.back() > gamma.front()))
      throw NotIdentifiable(
        "beta", "the windows span no strain (the strain rate is zero)");
    const std::size_t tail = std::max<std::size_t>(1, n / 4);
    const double      a_ss =
      std::accumulate(data.a.end() - tail, data.a.end(), 0.0) / tail;
    const double a_0  = data.a.front();
    const double amin = *std::min_element(data.a.begin(), data.a.end());
    const double amax = *std::max_element(data.a.begin(), data.a.end());
    if (!(amax > amin))
      throw NotIdentifiable("beta",
                            "the anisotropy does not change over the windows");
    // beta from the strain where half of the change a_0 -> a_ss is reached.
    double gamma_half = gamma.back() / 2;
    for (std::size_t k = 0; k < n; ++k)
      if (std::abs(data.a[k] - a_0) >= 0.5 * std::abs(a_ss - a_0))
        {
          gamma_half = std::max(gamma[k], 1e-3 * gamma.back());
          break;
        }

    FitProblem problem;
    problem.names    = {"beta", "a_ss", "a_0"};
    problem.positive = {true, false, false};
    problem.start    = Eigen::Vector3d(std::log(2.0) / gamma_half, a_ss, a_0);
    problem.y        = data.a;
    problem.weight.assign(n, 1.0);
    if (!data.a_stderr.empty())
      for (std::size_t k = 0; k < n; ++k)
        problem.weight[k] = 1 / (data.a_stderr[k] * data.a_stderr[k]);
    problem.model = [&data](const Eigen::VectorXd          &theta,
                            const std::vector<std::size_t> &idx,
                            Eigen::VectorXd                &f,
                            Eigen::MatrixXd                &J) {
      // A trial step that overflows is not a failure: a non-finite model
      // value has an infinite cost, and the line search halves the step.
      if (!std::isfinite(theta[0]) || !std::isfinite(theta[1]) ||
          !std::isfinite(theta[2]))
        {
          f.setConstant(NAN);
          J.setZero();
          return;
        }
      const EvolutionSolution sol =
        integrate_evolution(data, {theta[0], theta[1], theta[2]}, true);
      for (std::size_t k = 0; k < idx.size(); ++k)
        {
          f[k]     = sol.a[idx[k]];
          J.row(k) = sol.sensitivity.row(idx[k]);
        }
    };
    FitOptions options;
    options.method         = FitOptions::Method::gauss_newton;
    options.max_iterations = 100;
    options.step_tolerance = 1e-9;

    // The limit of no resolved transient (beta -> infinity: a = a_ss in every
    // window): its chi^2 against the fit's, a likelihood-ratio test of the two
    // parameters (beta, a_0) it lacks.
    double sw = 0, swa = 0;
    for (std::size_t k = 0; k < n; ++k)
      sw += problem.weight[k], swa += problem.weight[k] * data.a[k];
    double chi2_steady = 0;
    for (std::size_t k = 0; k < n; ++k)
      chi2_steady += problem.weight[k] * std::pow(data.a[k] - swa / sw, 2);
    // The strain, not the time: windows given by their strain have no time.
    std::ostringstream first;
    first << "the first window (at a strain of " << gamma[0] << ")";
    std::ostringstream steady;
    steady << "a constant anisotropy " << swa / sw << " has chi^2 "
           << chi2_steady << " over the " << n << " windows";
    auto failed_message = [&](const std::string &what) {
      return what + "; for comparison, " + steady.str() +
             ": the start-up may be over by " + first.str() +
             ", or the windows too noisy to show it";
    };

    FitResult r;
    try
      {
        r = fit_least_squares(problem, options);
      }
    catch (const NotIdentifiable &e)
      {
        throw NotIdentifiable("beta",
                              failed_message(std::string("the fit of ") +
                                             e.parameter() + " failed (" +
                                             e.why() + ")"));
      }
    catch (const FitFailed &e)
      {
        throw NotIdentifiable("beta",
                              failed_message(std::string("the fit failed (") +
                                             e.what() + ")"));
      }
    // Chi^2 difference with 2 degrees of freedom, in units of the variance:
    // the standard errors' (or the fit's residual variance when it is larger,
    // or when there are no standard errors).
    const double scale = data.a_stderr.empty() ? r.s2 : std::max(1.0, r.s2);
    const double delta =
      scale > 0 ? (chi2_steady - r.rss_weighted) / scale : INFINITY;
    if (!(delta > 5.99))
      {
        std::ostringstream m;
        m << "the fitted transient (beta " << r.theta[0]
          << ") lowers chi^2 by only " << delta
          << " against none (5.99 is the 95 % level for 2 parameters): "
          << steady.str()
          << " and fits them as well, so the start-up is not resolved: it is "
             "over by "
          << first.str() << ", or the windows are too noisy to show it";
        throw NotIdentifiable("beta", m.str());
      }
    // Resolved means within a decade: a shear path 1 / beta known only to a
    // factor of more than 10 is no measurement of it.
    if (!(r.lower[0] > 0) || !(r.upper[0] <= 10 * r.lower[0]))
      {
        std::ostringstream m;
        m << "beta = " << r.theta[0] << " has the 95 % interval [" << r.lower[0]
          << ", " << r.upper[0]
          << "], more than a factor 10 wide: the windows do not resolve the "
             "strain scale of the start-up (from "
          << first.str() << " on)";
        throw NotIdentifiable("beta", m.str());
      }
    return r;
  }

} // namespace shearband::calibration
