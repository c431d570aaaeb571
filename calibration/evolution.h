// The anisotropy evolution law along the strain path (DESIGN.md §4, claim 5):
//
//   da/dt = gamma_dot(t) beta (a_ss - a),   a(0) = a_0,      t = 0: the shear
//   starts,
//
// i.e. da/dgamma = beta (a_ss - a) with dgamma = gamma_dot dt. Closed form for
// any rate history: a(t) = a_ss + (a_0 - a_ss) exp(-beta Gamma(t)), Gamma(t) =
// int_0^t gamma_dot. The calibration integrates the ODE with SUNDIALS CVODES
// (BDF, dense Newton, tolerances below) in the strain Gamma, where its
// coefficients are constant, together with its forward sensitivities
// d a / d (beta, a_ss, a_0), and fits the three parameters by damped
// Gauss-Newton on time-window data. Windows that do not resolve the start-up
// are refused, naming beta (fit_evolution).
//
// Input (TransientData): one entry per time window after the shear starts, the
// window's centre time t_k [s], its strain rate gamma_dot_k [1/s] and its mean
// anisotropy a_k
// (+ standard error). gamma_dot(t) is the piecewise-linear interpolant of (t_k,
// gamma_dot_k), constant before t_0 and after the last window. Data given as
// (gamma_k, a_k) pairs (from_strain) use t = gamma and gamma_dot = 1.
//
// In fields.h5 (calibration/README.md): /transient/time,
// /transient/strain_rate, /transient/anisotropy [,
// /transient/anisotropy_stderr], or /transient/strain instead of time and
// strain_rate.
#pragma once

#include <Eigen/Dense>

#include <string>
#include <vector>

#include "calibration/least_squares.h"

namespace shearband::calibration
{

  struct TransientData
  {
    std::vector<double> t, gamma_dot, a,
      a_stderr; // a_stderr may be empty (equal weights)
    static TransientData
    from_strain(const std::vector<double> &gamma,
                const std::vector<double> &a,
                const std::vector<double> &a_stderr = {});
    std::size_t
    size() const
    {
      return t.size();
    }
    // Gamma(t_k) = int_0^{t_k} gamma_dot dt (exact for the piecewise-linear
    // rate).
    std::vector<double>
    accumulated_strain() const;
    // Throws std::invalid_argument naming what is wrong (sizes, order, signs,
    // finiteness).
    void
    check() const;
  };

  struct EvolutionParameters
  {
    double beta = 1, a_ss = 0, a_0 = 0;
  };

  struct EvolutionSolution
  {
    std::vector<double> a; // a(t_k)
    Eigen::MatrixXd
         sensitivity; // n x 3: d a(t_k) / d (beta, a_ss, a_0); empty without
    long steps = 0;   // CVODES internal steps
  };

  struct EvolutionTolerances
  {
    double relative = 1e-10, absolute = 1e-13;
  };

  // CVODES: a(t_k), with the forward sensitivities if asked for.
  EvolutionSolution
  integrate_evolution(const TransientData       &data,
                      const EvolutionParameters &p,
                      bool                       sensitivities,
                      const EvolutionTolerances &tol = {});

  // The closed form a(t_k).
  std::vector<double>
  evolution_closed_form(const TransientData       &data,
                        const EvolutionParameters &p);

  // Gauss-Newton with CVODES sensitivities; parameters "beta" (> 0), "a_ss",
  // "a_0". Start: a_0 = first window, a_ss = mean of the last quarter, beta =
  // ln 2 / (strain at half the change). Throws NotIdentifiable naming beta when
  // the windows cannot resolve it: fewer than 4 windows, no change of a, no
  // strain; a fit that fails or lowers chi^2 by less than 5.99 (95 %, 2
  // parameters) against a constant a (the start-up over by the first window,
  // which the message names); a 95 % interval of beta wider than a factor 10.
  FitResult
  fit_evolution(const TransientData &data);

} // namespace shearband::calibration
