// The constitutive laws of DESIGN.md §4 as plain value types: the friction
// coefficient mu(gamma_dot, p) with its two partial derivatives, and law.json
// reading/writing. No deal.II here: the calibration fits these objects and the
// continuum solver evaluates them at every quadrature point.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <string>
#include <variant>
#include <vector>

namespace shearband::law
{

  // mu and its partial derivatives at one (gamma_dot [1/s], p [Pa]).
  struct MuValue
  {
    double mu = 0, dmu_dgamma_dot = 0, dmu_dp = 0;
  };

  // mu_max(p): the maximal stress ratio (the yield surface).
  //   constant:    mu_max
  //   linear:      mu_max + slope p                 (slope in 1/Pa)
  //   exponential: mu_max + delta exp(-p / p_0)     (non-linear; p_0 in Pa)
  struct YieldSurface
  {
    enum class Form
    {
      constant,
      linear,
      exponential
    };
    Form   form   = Form::constant;
    double mu_max = 0.0;
    double slope  = 0.0;
    double delta = 0.0, p_0 = 1.0;

    double
    value(double p) const;
    double
    derivative(double p) const; // d mu_max / d p
  };

  // mu = mu_ref (gamma_dot / gamma_dot_ref)^n  (verification: exact Couette
  // solution).
  struct PowerLaw
  {
    double mu_ref = 0.0, gamma_dot_ref = 1.0, n = 1.0;
  };

  // mu = mu_max(p) [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)]. beta is the
  // rate of the evolution da/dgamma = beta (a_ss - a); it does not enter the
  // steady mu.
  struct StretchedExponential
  {
    YieldSurface mu_max;
    double       gamma_dot_0 = 1.0, alpha = 1.0, beta = 0.0;
  };

  // mu(I) of Jop, Forterre & Pouliquen (2006): I = gamma_dot d / sqrt(p /
  // rho_p), mu = mu_s + (mu_2 - mu_s) / (1 + I_0 / I).
  struct MuOfI
  {
    double mu_s = 0.0, mu_2 = 0.0, I_0 = 1.0, d = 1.0, rho_p = 1.0;
  };

  // mu = mu_max(p), independent of the rate (the solver regularises |grad
  // omega|).
  struct RateIndependent
  {
    YieldSurface mu_max;
  };

  // The nonlocal fluidity model of Henann & Kamrin (2013):
  //   gamma_dot = g mu,  xi^2 lap g = g - g_loc,
  //   g_loc(mu, p) = sqrt(p / rho_p) (1 - mu_s / mu) / (b d) for mu > mu_s,
  //   else 0, xi(mu) = A d / sqrt|mu - mu_s|.
  struct NonlocalFluidity
  {
    double mu_s = 0.0, b = 1.0, A = 0.0, d = 1.0, rho_p = 1.0;

    struct Value
    {
      double value = 0, d_dmu = 0, d_dp = 0;
    };
    Value
    g_loc(double mu, double p) const;
    Value
    xi(double mu) const; // d_dp = 0; at mu == mu_s xi is infinite
    // The local limit (A -> 0, g = g_loc): mu = mu_s + b I, I = gamma_dot d /
    // sqrt(p / rho_p).
    MuValue
    local(double gamma_dot, double p) const;
  };

  using Law = std::variant<PowerLaw,
                           StretchedExponential,
                           MuOfI,
                           RateIndependent,
                           NonlocalFluidity>;

  // mu(gamma_dot, p) and its partial derivatives, for gamma_dot >= 0 and p >=
  // 0. Throws std::domain_error for negative arguments. At gamma_dot = 0 a
  // derivative may be +infinity (power law with n < 1, stretched exponential
  // with alpha < 1): the solver evaluates at a regularised gamma_dot > 0. For
  // NonlocalFluidity this is its local limit (NonlocalFluidity::local); the
  // solver treats the nonlocal model separately, with g as a second field.
  MuValue
  evaluate(const Law &law, double gamma_dot, double p);

  // The fitted parameters of a law by their law.json names (the flow
  // calibration varies them and needs d mu / d theta at every quadrature point,
  // hence the enum).
  enum class Parameter
  {
    mu_ref,
    gamma_dot_ref,
    n,
    mu_max,
    mu_max_slope,
    mu_max_delta,
    p_0,
    gamma_dot_0,
    alpha,
    mu_s,
    mu_2,
    I_0,
    b,
    A
  };
  // The numeric parameters of LAW's family in law.json order: mu_max(p)'s terms
  // by its form; not beta (it does not enter the steady mu), d or rho_p.
  std::vector<std::string>
  parameter_names(const Law &law);
  // Throws std::invalid_argument naming the parameter when LAW has no such
  // parameter.
  Parameter
  parameter_of(const Law &law, const std::string &name);
  double
  parameter_value(const Law &law, Parameter k);
  void
  set_parameter(Law &law, Parameter k, double value);
  // d mu / d theta_k at (gamma_dot, p) for the local laws; for
  // nonlocal_fluidity, of its local limit mu_s + b I (A does not enter it: the
  // solver differentiates the fluidity equation).
  double
  mu_parameter_derivative(const Law &law,
                          Parameter  k,
                          double     gamma_dot,
                          double     p);

  // "power_law", "stretched_exponential", "mu_of_I", "rate_independent",
  // "nonlocal_fluidity".
  std::string
  model_name(const Law &law);

  // The law families, in the pipeline's order, and what fits each: the stress
  // calibration
  // (`calibrate` from the bins' mu and strain rate) and the flow calibration
  // (`calibrate
  // --flow`, through the continuum). nonlocal_fluidity comes last: its stress
  // fit needs a curvature of g = gamma_dot / mu that a small scene may not
  // resolve.
  struct Family
  {
    const char *name;
    bool        from_stresses; // one of calibrate's candidates for law.json
    bool        from_flow;     // one of calibrate --flow's candidates
  };
  const std::vector<Family> &
  families();
  std::vector<std::string>
  family_names(); // every family, in the order above
  std::vector<std::string>
  stress_family_names(); // from_stresses
  std::vector<std::string>
  flow_family_names(); // from_flow
  // Throws InputError naming `file` and `entry` unless `name` is a family.
  void
  check_family(const std::string &name,
               const std::string &file,
               const std::string &entry);

  // The publications a law family comes from, for law.json and the report
  // (empty: none).
  std::vector<std::string>
  model_references(const std::string &model);

  // law.json (DESIGN.md §6): reads "model" and "parameters". A missing,
  // non-numeric, out-of-range or unknown parameter is an InputError naming FILE
  // and "parameters/NAME".
  Law
  law_from_json(const nlohmann::json &document, const std::string &file);
  Law
  read_law_file(const std::string &path);
  // The "parameters" object of law.json (law_from_json({"model", "parameters"})
  // inverts it).
  nlohmann::json
  parameters_to_json(const Law &law);
  // {"model": ..., "parameters": ...}
  nlohmann::json
  law_to_json(const Law &law);

} // namespace shearband::law
