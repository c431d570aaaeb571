// Calibration on the flow (DESIGN.md §4; issue #16): a law's parameters fitted
// so that the continuum solution reproduces the DEM's omega/Omega at the
// selected bins,
//
//   minimise  chi^2(theta) = sum_b ((omega_FE(theta; r_b, z_b) - omega_DEM,b) /
//   (Omega sigma_b))^2,
//
// sigma_b the block standard error of omega/Omega, raised to calibration/flow
// stderr floor. The finite-element solver runs inside the loop (warm-started
// from the last solution); the Jacobian d omega_FE / d theta comes from the
// converged Newton system (Solver::sensitivities). Levenberg-Marquardt on log
// theta with the covariance, intervals and AIC of calibration/least_squares.h.
//
// The torque balance is homogeneous in mu, so the flow does not see the stress
// level: scaling a local law by c, or (mu_s, b, A^2) of the nonlocal model by
// 1/c, leaves omega unchanged (tests/test_flow_sensitivity.cc). The level
// therefore comes from the stress data of the bin calibration, and the flow
// fits the shape:
//   stretched_exponential  gamma_dot_0, alpha      mu_max(p): the yield surface
//   (rate_independent's fit) power_law              n mu_ref: weighted least
//   squares on mu at the fitted n mu_of_I                mu_2, I_0 mu_s: the
//   yield value (the local limit mu_s + b I) nonlocal_fluidity      b, A mu_s:
//   the yield value
// For mu_of_I and nonlocal_fluidity the flow fixes mu_2 / mu_s, b / mu_s and
// A^2 / mu_s, so the interval of mu_s is carried into those of mu_2, b and A
// exactly (stated in law.json).
//
// This module sits above calibration/ (the stress fits, the least squares) and
// continuum/ (the solver), and below app/.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <iosfwd>
#include <string>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/laws.h"
#include "common/fields_file.h"
#include "common/scene.h"
#include "continuum/continuum.h"

namespace shearband::flowfit
{

  // The DEM's omega/Omega at the bins the calibration selects, with their
  // standard errors.
  struct FlowData
  {
    std::vector<double> r, z, omega_over_Omega, sigma;
    double              stderr_floor = 0;
    std::size_t         floored =
      0; // bins whose standard error was raised to the floor
    std::size_t
    size() const
    {
      return r.size();
    }
  };

  // FILE names the fields file in errors. Refuses (InputError naming
  // parameters/PARAMETER) a field without omega_over_Omega, or one with no band
  // at the selected bins (all at rest or all turning: the spread of omega/Omega
  // is below 0.1).
  FlowData
  flow_data(const FieldsData             &fields,
            const calibration::Selection &selection,
            double                        stderr_floor,
            const std::string            &file,
            const std::string            &parameter);

  struct FlowFitOptions
  {
    double stderr_floor   = 0.01;
    int    max_iterations = 200;
  };

  // One family's flow fit: the law with its free parameters fitted (and its
  // fixed ones set), the fit statistics, the number of finite-element solves.
  struct FlowCandidate
  {
    std::string              model, status = "ok";
    law::Law                 law;
    calibration::FitResult   fit;
    std::vector<std::string> free; // the fitted parameters
    nlohmann::json           fixed =
      nlohmann::json::object(); // the parameters taken from the stress data,
                                // with their source
    nlohmann::json uncertainty =
      nlohmann::json::object(); // every parameter of the law that has one
    int    fe_solves = 0;
    double seconds = 0, rms = 0, chi2 = 0;
    // A fit that ran to a bound: the index (in FREE) of the parameter, the
    // bound it ran to.
    int    at_bound = -1;
    double bound    = 0;
    // Set when the law is the limit law at that bound, the other parameters
    // fitted (calibrate_flow).
    nlohmann::json limit;
    bool
    ok() const
    {
      return status == "ok";
    }
  };

  // A free parameter of a flow fit: its name, its bounds, and what it means
  // when the fit runs to a bound (the limit law the data cannot tell from this
  // one).
  struct FreeParameter
  {
    std::string name;
    double      lower = 0, upper = INFINITY;
    std::string at_lower, at_upper;
    double      margin = 3; // a fit within this factor of a bound has run to it
  };

  // Fits the FREE parameters of START (whose other parameters stay as they are)
  // to DATA with the solver of PROBLEM; the start values are the best of a
  // small grid (STARTS: one row of values per grid point, in the order of
  // FREE). A trial outside the bounds costs infinity, and a fit that ends
  // within the margin of a bound is "not identifiable" with the bound's
  // meaning. Never throws for a fit that fails: the status says why, naming the
  // parameter.
  FlowCandidate
  fit_flow(const continuum::ProblemData           &problem,
           const law::Law                         &start,
           const std::vector<FreeParameter>       &free,
           const std::vector<std::vector<double>> &starts,
           const FlowData                         &data,
           const FlowFitOptions                   &options,
           std::ostream                           &log);

  // A fit whose parameter runs to a bound (the data cannot tell the law from
  // its limit there) is refitted as that limit law: the parameter fixed at the
  // bound, the others fitted. When that converges inside its bounds, the
  // candidate is the limit law, said in `limit` (its intervals are conditional
  // on the fixed value); otherwise it keeps the first fit's status.
  FlowCandidate
  fit_flow_or_limit(const continuum::ProblemData           &problem,
                    const law::Law                         &start,
                    const std::vector<FreeParameter>       &free,
                    const std::vector<std::vector<double>> &starts,
                    const FlowData                         &data,
                    const FlowFitOptions                   &options,
                    std::ostream                           &log);

  // The whole law.json of `shearband calibrate FIELDS --flow`: the stress
  // calibration (its candidates and the seed's claims), then the flow fit of
  // every flow family (or only MODEL), the law written being the lowest flow
  // AIC (or MODEL). PROBLEM is the continuum problem of the calibration scene
  // (its mesh, pressure and solver settings; adaptive cycles are not used).
  nlohmann::json
  calibrate_flow(const FieldsData                      &fields,
                 const calibration::TransientInput     &transient,
                 const calibration::CalibrationOptions &stress_options,
                 const continuum::ProblemData          &problem,
                 const FlowFitOptions                  &options,
                 const std::string                     &model,
                 const std::string                     &file,
                 std::ostream                          &log);

} // namespace shearband::flowfit
