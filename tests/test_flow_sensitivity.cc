// The continuum solver inside the flow calibration: the sensitivities d omega /
// d theta from the converged Newton system against finite differences of whole
// solves, for every family the flow is fitted with, Q1 and Q2, and the nonlocal
// system; the warm-started re-solve; and the scale invariance that makes the
// stress level unidentifiable from the flow alone.
#include <catch2/catch.hpp>

#include <cmath>
#include <iostream>
#include <vector>

#include "calibration/laws.h"
#include "continuum/continuum.h"
#include "continuum_fixtures.h"

using namespace shearband;
using namespace shearband::continuum;

namespace
{

  // Points inside the seed cell (H = 24 mm), away from the walls.
  void
  interior_points(const ProblemData   &d,
                  std::vector<double> &r,
                  std::vector<double> &z)
  {
    for (int i = 1; i <= 9; ++i)
      for (int j = 1; j <= 5; ++j)
        {
          r.push_back(d.R_i + (d.R_o - d.R_i) * i / 10.0);
          z.push_back(d.H * j / 6.0);
        }
  }

  const law::Law glass =
    law::NonlocalFluidity{0.3819,
                          0.9377,
                          0.48,
                          2.2e-3,
                          2500.0}; // tests/test_nonlocal.cc's glass beads

  // max_b |a_b - b_b| / max_b |b_b|
  double
  relative_difference(const std::vector<double> &a,
                      const std::vector<double> &b)
  {
    double diff = 0, scale = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
      {
        diff  = std::max(diff, std::abs(a[i] - b[i]));
        scale = std::max(scale, std::abs(b[i]));
      }
    return diff / scale;
  }

} // namespace

TEST_CASE(
  "flow sensitivities: d omega / d theta from the Newton system against finite differences of solves",
  "[flow][continuum]")
{
  struct Case
  {
    law::Law                 law;
    std::vector<std::string> parameters;
  };
  const std::vector<Case> cases = {
    {law::PowerLaw{0.4, 1e-2, 0.3}, {"mu_ref", "n"}},
    {law::StretchedExponential{
       {law::YieldSurface::Form::exponential, 0.3, 0, 0.1, 150.0},
       0.05,
       0.45,
       0.0},
     {"gamma_dot_0", "alpha", "mu_max", "mu_max_delta", "p_0"}},
    {law::MuOfI{0.38, 0.64, 0.279, 2.2e-3, 2000.0}, {"mu_s", "mu_2", "I_0"}},
    {glass, {"mu_s", "b", "A"}},
  };
  for (const auto &c : cases)
    for (const int degree : {1, 2})
      {
        const bool nonlocal =
          std::holds_alternative<law::NonlocalFluidity>(c.law);
        // h = 3 mm resolves the nonlocal model's cooperativity length
        // (continuum/README.md).
        ProblemData d = test::split_bottom_seed(degree, nonlocal ? 3 : 2);
        // Tight for the local laws; the nonlocal model's ln g reaches rounding
        // at 100 x 1e-10.
        d.tolerance = nonlocal ? 1e-10 : 1e-12;
        std::vector<double> r, z;
        interior_points(d, r, z);
        Solver solver(d, c.law);
        solver.run();
        std::vector<law::Parameter> ks;
        for (const auto &name : c.parameters)
          ks.push_back(law::parameter_of(c.law, name));
        const Solver::PointSensitivities s = solver.sensitivities(ks, r, z);
        std::cout << "flow sensitivity " << law::model_name(c.law) << " Q"
                  << degree << ": " << solver.report().path << "\n";
        REQUIRE(s.d_omega.size() == ks.size());
        for (std::size_t k = 0; k < ks.size(); ++k)
          {
            const double theta = law::parameter_value(c.law, ks[k]),
                         h     = 1e-5 * std::abs(theta);
            // The shifted solves start from the base solution (resolve), as in
            // the calibration.
            std::vector<double> omega[2];
            for (int side = 0; side < 2; ++side)
              {
                law::Law shifted = c.law;
                law::set_parameter(shifted,
                                   ks[k],
                                   theta + (side == 0 ? h : -h));
                solver.resolve(shifted);
                omega[side] = solver.sensitivities({}, r, z).omega;
              }
            solver.resolve(c.law);
            std::vector<double> fd(r.size());
            for (std::size_t b = 0; b < r.size(); ++b)
              fd[b] = (omega[0][b] - omega[1][b]) / (2 * h);
            // In units of Omega per unit relative change of theta (theta d
            // omega / d theta): the level parameters (mu_ref) have no influence
            // at all, so a relative error means nothing.
            double error = 0, size = 0;
            for (std::size_t b = 0; b < r.size(); ++b)
              {
                error = std::max(error,
                                 std::abs(theta * (s.d_omega[k][b] - fd[b])) /
                                   d.Omega);
                size  = std::max(size, std::abs(theta * fd[b]) / d.Omega);
              }
            std::cout << "flow sensitivity " << law::model_name(c.law) << " Q"
                      << degree << " d omega / d log " << c.parameters[k]
                      << ": max " << size << " Omega, max |s - FD| " << error
                      << " Omega\n";
            INFO(law::model_name(c.law)
                 << " Q" << degree << " " << c.parameters[k] << ": " << error);
            CHECK(error < 1e-6 * std::max(size, 1e-2));
          }
      }
}

TEST_CASE(
  "flow sensitivities: a warm-started re-solve gives the fresh solve's omega",
  "[flow][continuum]")
{
  for (const auto &[law0, name] : std::vector<std::pair<law::Law, std::string>>{
         {law::PowerLaw{0.4, 1e-2, 0.3}, "n"}, {glass, "A"}})
    {
      const ProblemData   d = test::split_bottom_seed(2, 2);
      std::vector<double> r, z;
      interior_points(d, r, z);
      Solver warm(d, law0);
      warm.run();
      law::Law             law1 = law0;
      const law::Parameter k    = law::parameter_of(law0, name);
      law::set_parameter(law1, k, 0.8 * law::parameter_value(law0, k));
      const SolveReport rep = warm.resolve(law1);
      Solver            fresh(d, law1);
      const SolveReport fresh_rep = fresh.run();
      const double      diff =
        relative_difference(warm.sensitivities({}, r, z).omega,
                            fresh.sensitivities({}, r, z).omega);
      std::cout << "warm start " << law::model_name(law0) << ": " << rep.path
                << ", " << rep.newton_iterations << " Newton against "
                << fresh_rep.newton_iterations
                << " from the start; max |d omega| / max omega = " << diff
                << "\n";
      CHECK(rep.path.rfind("warm start: ", 0) == 0);
      CHECK(rep.newton_iterations < fresh_rep.newton_iterations);
      CHECK(diff < 1e-8);
    }
}

// The torque balance is homogeneous in mu: a local law scaled by c gives the
// same omega, and the nonlocal model is invariant under (mu_s, b, A^2) ->
// (mu_s, b, A^2) / c (g -> c g). So the flow cannot fix the stress level: the
// flow calibration takes it (mu_max(p), mu_s) from the stresses.
TEST_CASE("flow sensitivities: the flow does not see the stress level",
          "[flow][continuum]")
{
  const ProblemData   d = test::split_bottom_seed(2, 2);
  std::vector<double> r, z;
  interior_points(d, r, z);
  const double c = 1.7;
  {
    const law::MuOfI base{0.38, 0.64, 0.279, 2.2e-3, 2000.0};
    law::MuOfI       scaled = base;
    scaled.mu_s *= c;
    scaled.mu_2 *= c;
    Solver a(d, base), b(d, scaled);
    a.run();
    b.run();
    const double diff = relative_difference(a.sensitivities({}, r, z).omega,
                                            b.sensitivities({}, r, z).omega);
    std::cout << "scale invariance mu_of_I: " << diff << "\n";
    CHECK(diff < 1e-9);
  }
  {
    law::NonlocalFluidity base   = std::get<law::NonlocalFluidity>(glass),
                          scaled = base;
    scaled.mu_s /= c;
    scaled.b /= c;
    scaled.A /= std::sqrt(c);
    Solver a(d, base), b(d, scaled);
    a.run();
    b.run();
    const double diff = relative_difference(a.sensitivities({}, r, z).omega,
                                            b.sensitivities({}, r, z).omega);
    std::cout << "scale invariance nonlocal_fluidity: " << diff << "\n";
    CHECK(diff < 1e-3); // broken only by the smoothing delta of |mu - mu_s|
                        // (continuum/nonlocal.cc)
  }
}
