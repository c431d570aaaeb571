// The law families as fit problems: for each, the parameters (with their law.json names),
// the model f(theta) at the bins with its parameter Jacobian, start values, and the
// law::Law the fitted theta stands for. The values are the laws' own (calibration/laws.h);
// the Jacobians d mu / d theta are here (tested against finite differences).
//
//   yield surface mu_max(p):  constant    mu_max
//                             linear      mu_max + mu_max_slope p
//                             exponential mu_max + mu_max_delta exp(-p / p_0)
//   stretched_exponential     mu_max(p) [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)]
//   mu_of_I                   mu_s + (mu_2 - mu_s) / (1 + I_0 / I)
//   power_law                 mu_ref (gamma_dot / gamma_dot_ref)^n, gamma_dot_ref fixed at the
//                             geometric mean rate of the bins (it is not separately identifiable)
//   rate_independent          mu_max(p)
//
// Start values: the parameters that enter linearly are solved for exactly on a small grid
// of the non-linear ones (gamma_dot_0, alpha; I_0; p_0), and the best grid point starts LM.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "calibration/laws.h"
#include "calibration/least_squares.h"

namespace shearband::calibration {

// The independent variables of the bins (gamma_dot [1/s], p [Pa], I), and d, rho_p.
struct FitData {
  std::vector<double> gamma_dot, p, I;
  double d = 0, rho_p = 0;
  std::size_t size() const { return p.size(); }
};

enum class YieldForm { constant, linear, exponential };
std::string form_name(YieldForm f);

struct ModelSpec {
  std::string model;  // law.json name
  std::string form;   // the yield-surface form ("" for mu_of_I and power_law)
  std::vector<std::string> names;
  std::vector<bool> positive;
  ModelFunction f;
  std::function<law::Law(const Eigen::VectorXd&)> to_law;
  // The problem on data y with weights w; start values from the data.
  FitProblem problem(const std::vector<double>& y, const std::vector<double>& w) const;
  std::function<Eigen::VectorXd(const std::vector<double>& y, const std::vector<double>& w)> start;
};

// mu_max(p) alone (envelopes and rate_independent). The data x are the bins' pressures.
ModelSpec yield_surface_model(const FitData& data, YieldForm form, const std::string& model = "rate_independent");
// a_max [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)], a_max constant (the seed's lower bound).
ModelSpec lower_bound_model(const FitData& data);
ModelSpec stretched_exponential_model(const FitData& data, YieldForm form);
ModelSpec mu_of_I_model(const FitData& data);
ModelSpec power_law_model(const FitData& data);

}  // namespace shearband::calibration
