// The law families as fit problems: for each, the parameters (with their
// law.json names), the model f(theta) at the bins with its parameter Jacobian,
// start values, and the law::Law the fitted theta stands for. The values are
// the laws' own (calibration/laws.h); the Jacobians d mu / d theta are here
// (tested against finite differences).
//
//   yield surface mu_max(p):  constant    mu_max
//                             linear      mu_max + mu_max_slope p
//                             exponential mu_max + mu_max_delta exp(-p / p_0)
//   stretched_exponential     mu_max(p) [1 - exp(-(gamma_dot /
//   gamma_dot_0)^alpha)] mu_of_I                   mu_s + (mu_2 - mu_s) / (1 +
//   I_0 / I) power_law                 mu_ref (gamma_dot / gamma_dot_ref)^n,
//   gamma_dot_ref fixed at the
//                             geometric mean rate of the bins (it is not
//                             separately identifiable)
//   rate_independent          mu_max(p)
//   local_limit               mu_s + b I (the nonlocal fluidity model's local
//   limit, A -> 0) fluidity                  the nonlocal fluidity equation per
//   unit g at the stencil bins
//                             (FluidityData): |mu - mu_s| (1 - g_loc / g) - A^2
//                             d^2 lap g / g = 0
//
// Start values: the parameters that enter linearly are solved for exactly on a
// small grid of the non-linear ones (gamma_dot_0, alpha; I_0; p_0; mu_s of the
// fluidity equation, which is linear in 1/b and A^2), and the best grid point
// starts LM.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "calibration/laws.h"
#include "calibration/least_squares.h"

namespace shearband::calibration
{

  // The independent variables of the bins (gamma_dot [1/s], p [Pa], I), and d,
  // rho_p.
  struct FitData
  {
    std::vector<double> gamma_dot, p, I;
    double              d = 0, rho_p = 0;
    std::size_t
    size() const
    {
      return p.size();
    }
  };

  enum class YieldForm
  {
    constant,
    linear,
    exponential
  };
  std::string
  form_name(YieldForm f);

  struct ModelSpec
  {
    std::string model; // law.json name
    std::string form;  // the yield-surface form ("" for mu_of_I and power_law)
    std::vector<std::string>                         names;
    std::vector<bool>                                positive;
    ModelFunction                                    f;
    std::function<law::Law(const Eigen::VectorXd &)> to_law;
    // The problem on data y with weights w; start values from the data.
    FitProblem
    problem(const std::vector<double> &y, const std::vector<double> &w) const;
    std::function<Eigen::VectorXd(const std::vector<double> &y,
                                  const std::vector<double> &w)>
      start;
  };

  // mu_max(p) alone (envelopes and rate_independent). The data x are the bins'
  // pressures.
  ModelSpec
  yield_surface_model(const FitData     &data,
                      YieldForm          form,
                      const std::string &model = "rate_independent");
  // Starts of the exponential form mu_max + delta exp(-p / p_0) at its
  // limits, from the constant form's fit (delta -> 0) and the linear form's
  // (p_0 far beyond the pressures P: delta exp(-p / p_0) ~ delta - delta p /
  // p_0); a form not fitted (empty theta) gives none.
  std::vector<Eigen::VectorXd>
  nested_yield_starts(const FitResult           &constant,
                      const FitResult           &linear,
                      const std::vector<double> &p);

  // a_max [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)], a_max constant (the
  // seed's lower bound).
  ModelSpec
  lower_bound_model(const FitData &data);
  ModelSpec
  stretched_exponential_model(const FitData &data, YieldForm form);
  ModelSpec
  mu_of_I_model(const FitData &data);
  ModelSpec
  power_law_model(const FitData &data);
  ModelSpec
  local_limit_model(const FitData &data);

  // The bins where the nonlocal fluidity equation is evaluated
  // (calibration/fluidity.h): the measured mu, the fluidity g = gamma_dot / mu,
  // its Laplacian, p; d and rho_p.
  struct FluidityData
  {
    std::vector<double> mu, g, laplacian, p;
    double              d = 0, rho_p = 0;
    std::size_t
    size() const
    {
      return mu.size();
    }
  };
  // Parameters mu_s, b, A (law.json's names); the data y are zeros (the
  // equation's residual is the model value), the residual is per unit g, so it
  // is dimensionless like mu.
  ModelSpec
  fluidity_model(const FluidityData &data);

} // namespace shearband::calibration
