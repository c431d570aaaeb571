// The continuum solver's non-linear strategies: hard cases converge or stop
// with a clear message, KINSOL against our Newton, and mesh sequencing against
// the direct solve.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <vector>

#include "app/scene_parameters.h"
#include "calibration/laws.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "continuum/continuum.h"
#include "continuum_fixtures.h"

using namespace shearband;
using namespace shearband::continuum;
namespace
{

  struct HardResult
  {
    SolveReport report;
    double
      surface_mid; // omega/Omega at mid-radius, top sample row (z = 23/24 H)
  };

  // Solves one hard case; it must converge with a finite solution within [0,
  // Omega] up to `overshoot`: with the jump at the slit the discrete solution
  // is not monotone (Gibbs-like over- and undershoots of the FE_Q interpolant
  // next to the slit, shrinking with h).
  HardResult
  hard_case(const std::string &name,
            const ProblemData &d,
            const law::Law    &law,
            double             overshoot = 0.02)
  {
    Solver              solver(d, law);
    const SolveReport   rep = solver.run();
    std::vector<double> r, z;
    for (int k = 0; k < 40; ++k)
      r.push_back(d.R_i + (k + 0.5) * (d.R_o - d.R_i) / 40);
    for (int k = 0; k < 12; ++k)
      z.push_back((k + 0.5) * d.H / 12);
    const FieldsData f  = solver.sample(r, z);
    double           lo = 1e300, hi = -1e300;
    for (const double w : f.fields.at("omega_over_Omega"))
      {
        REQUIRE(std::isfinite(w));
        lo = std::min(lo, w);
        hi = std::max(hi, w);
      }
    const double        top = z.back();
    std::vector<double> surface;
    for (std::size_t ir = 0; ir < r.size(); ++ir)
      surface.push_back(f.at("omega_over_Omega", z.size() - 1, ir));
    std::cout << "hard case " << name << ": " << rep.n_cells << " cells, "
              << rep.n_dofs << " dofs; path " << rep.path << "; newton "
              << rep.newton_iterations << ", picard " << rep.picard_iterations
              << ", continuation " << rep.continuation_steps << "; |R| "
              << rep.initial_residual << " -> " << rep.final_residual << "; "
              << rep.wall_seconds << " s; omega/Omega in [" << lo << ", " << hi
              << "]; at z = " << top << ": omega/Omega(r = " << r[20]
              << ") = " << surface[20] << "\n";
    CHECK(rep.converged);
    CHECK(lo > -overshoot);
    CHECK(hi < 1 + overshoot);
    return {rep, surface[20]};
  }

} // namespace

TEST_CASE(
  "continuum: hard cases converge (or stop with a clear message), never NaN",
  "[continuum]")
{
  const law::YieldSurface flat{
    law::YieldSurface::Form::constant, 0.35, 0, 0, 1};
  SECTION("rate exponent n = alpha = 0.05 (nearly rate independent)")
  {
    hard_case("power law n = 0.05",
              test::split_bottom_seed(2, 3),
              law::PowerLaw{0.4, 1.0, 0.05});
    hard_case("stretched exponential alpha = 0.05",
              test::split_bottom_seed(2, 3),
              law::StretchedExponential{flat, 0.5, 0.05, 10});
  }
  SECTION(
    "rate independent: the minimum-dissipation limit, through continuation")
  {
    hard_case("rate independent",
              test::split_bottom_seed(2, 3),
              law::RateIndependent{flat});
  }
  SECTION("fill height H/R_s = 0.8: the band closes below the surface")
  {
    ProblemData d = test::split_bottom_seed(2, 3);
    d.H           = 0.8 * d.R_s;
    d.pressure = [H = d.H](double, double z) { return 1200 * 9.81 * (H - z); };
    // The dome: the surface turns with the outer ring (at H/R_s = 0.28 it is
    // nearly at rest there: 0.064).
    CHECK(hard_case("H/R_s = 0.8", d, test::seed_law()).surface_mid > 0.5);
    CHECK(
      hard_case("H/R_s = 0.28", test::split_bottom_seed(2, 3), test::seed_law())
        .surface_mid < 0.2);
  }
  SECTION("p -> 0 at the free surface with mu(I) (I -> infinity there)")
  {
    hard_case("mu(I), lithostatic p",
              test::split_bottom_seed(2, 3),
              law::MuOfI{0.38, 0.64, 0.279, 2.2e-3, 2000.0});
  }
  SECTION("a mesh of 4 cells across with the slit singularity, degree 1 and 2")
  {
    for (const int degree : {1, 2})
      {
        ProblemData d      = test::split_bottom_seed(degree, 0);
        d.coarse_cell_size = (d.R_o - d.R_i) / 4;
        // measured: undershoot 0.18 % (Q1); 4.4 % under, 5.2 % over (Q2) of
        // Omega on this mesh
        const SolveReport rep =
          hard_case("4 cells across, degree " + std::to_string(degree),
                    d,
                    test::seed_law(),
                    0.06)
            .report;
        CHECK(rep.n_cells == 4 * 1);
      }
  }
  SECTION(
    "a compressed exponential, alpha = 2.58 (fitted to the CI scene's DEM fields)")
  {
    // mu rises from 0 to mu_max within a factor ~3 in the rate: the 12-point
    // quadrature of Psi in D is then less accurate than D's decrease near the
    // solution, and the Armijo search on D alone took t ~ 1e-6 steps at |R| ~
    // 7e-7 until every fallback failed (2 min 22 s). The exact derivative
    // search converges (continuation, ~3 s).
    const Scene ci = read_scene(std::string(SHEARBAND_SOURCE_DIR) +
                                "/inputs/split_bottom_ci.prm");
    ProblemData d  = continuum::problem_data(ci);
    d.refinements  = 3;
    const auto res =
      hard_case("compressed exponential alpha = 2.58, CI cell",
                d,
                law::StretchedExponential{
                  {law::YieldSurface::Form::constant, 0.19988, 0, 0, 1},
                  0.045546,
                  2.5757,
                  0});
    CHECK(res.report.newton_iterations < 100);
  }
  SECTION(
    "rate independent with mu_max(p) = 0.115 - 0.097 exp(-p / 47 Pa) (the quick scene's DEM fit)")
  {
    // mu_max falls to 0.018 at the free surface. The continuation's Newton
    // converged one step after its iteration limit (|R| 2.5e-7 -> 1.3e-8 at
    // iteration 30); cut off there, a Picard fallback of 300 iterations and a
    // halved step followed (9.6 s, 128 Newton, 600 Picard). A converging Newton
    // now gets up to 10 more iterations.
    const Scene quick = read_scene(std::string(SHEARBAND_SOURCE_DIR) +
                                   "/inputs/split_bottom_quick.prm");
    ProblemData d     = continuum::problem_data(quick);
    d.pressure        = [H = d.H](double, double z) {
      return 1270.27 * 9.81 * (H - z);
    }; // the run's DEM density
    const auto res = hard_case(
      "rate independent, exponential mu_max(p) to 0.018 at p = 0, quick cell",
      d,
      law::RateIndependent{
        {law::YieldSurface::Form::exponential, 0.11477, 0, -0.096949, 47.327}});
    CHECK(res.report.picard_iterations == 0);
    CHECK(res.report.newton_iterations < 100);
  }
  SECTION("non-linear mu_max(p) = 0.3 + 0.1 exp(-p / 150 Pa)")
  {
    hard_case("exponential mu_max(p)",
              test::split_bottom_seed(2, 3),
              law::StretchedExponential{
                {law::YieldSurface::Form::exponential, 0.3, 0, 0.1, 150.0},
                0.5,
                0.45,
                10});
  }
}

namespace
{

  // max |omega_a - omega_b| / Omega on a 40 x 12 grid of the cell.
  double
  max_difference(const Solver &a, const Solver &b, const ProblemData &d)
  {
    double m = 0;
    for (int i = 0; i < 40; ++i)
      for (int k = 0; k < 12; ++k)
        {
          const double r = d.R_i + (i + 0.5) * (d.R_o - d.R_i) / 40,
                       z = (k + 0.5) * d.H / 12;
          m              = std::max(m, std::abs(a.omega(r, z) - b.omega(r, z)));
        }
    return m / d.Omega;
  }

} // namespace

TEST_CASE(
  "continuum: KINSOL agrees with our Newton and a KINSOL failure falls back to it (reported)",
  "[continuum][kinsol]")
{
  struct Case
  {
    std::string name;
    ProblemData data;
    law::Law    law;
  };
  const std::vector<Case> cases = {{"couette power law n = 0.5",
                                    test::couette_power_law_cell(2, 3),
                                    law::PowerLaw{0.4, 1.0, 0.5}},
                                   {"seed split bottom, stretched exponential",
                                    test::split_bottom_seed(2, 3),
                                    test::seed_law()}};
  for (const auto &c : cases)
    {
      ProblemData k      = c.data;
      k.nonlinear_solver = NonlinearSolver::kinsol;
      Solver             newton(c.data, c.law), kinsol(k, c.law);
      const SolveReport &a    = newton.run();
      const SolveReport &b    = kinsol.run();
      const double       diff = max_difference(newton, kinsol, c.data);
      std::cout << "kinsol " << c.name << ": path " << b.path << ", "
                << b.kinsol_iterations << " KINSOL iterations, |R| "
                << b.initial_residual << " -> " << b.final_residual << ", "
                << b.wall_seconds << " s; newton: " << a.newton_iterations
                << " iterations, " << a.wall_seconds << " s; max |diff|/Omega "
                << diff << "\n";
      CHECK(b.path.find("kinsol") == 0);
      CHECK(b.path.find("failed") == std::string::npos);
      CHECK(b.kinsol_iterations > 0);
      CHECK(b.newton_iterations == 0);
      CHECK(diff < 1e-8);
    }
  SECTION(
    "rate independent (mu = 0.35): KINSOL's line search on |F| stalls, our Newton path takes over")
  {
    ProblemData d      = test::split_bottom_seed(2, 3);
    d.nonlinear_solver = NonlinearSolver::kinsol;
    Solver             solver(d,
                  law::RateIndependent{
                    {law::YieldSurface::Form::constant, 0.35, 0, 0, 1}});
    const SolveReport &rep = solver.run();
    std::cout << "kinsol rate independent: path " << rep.path << "; kinsol "
              << rep.kinsol_iterations << ", newton " << rep.newton_iterations
              << ", continuation " << rep.continuation_steps << "\n";
    CHECK(rep.converged);
    CHECK_THAT(rep.path,
               Catch::StartsWith("kinsol") && Catch::Contains("failed") &&
                 Catch::Contains("-> newton ("));
  }
}

TEST_CASE(
  "continuum: mesh sequencing when Newton stalls gives the direct solve's solution",
  "[continuum][sequencing]")
{
  // Power law n = 0.05 on the seed cell: Newton from the linear start stalls
  // (10 damped steps).
  const law::Law law       = law::PowerLaw{0.4, 1.0, 0.05};
  ProblemData    direct    = test::split_bottom_seed(2, 3),
              sequenced    = test::split_bottom_seed(2, 3);
  direct.fallback_order    = {"continuation"};
  sequenced.fallback_order = {"sequencing", "continuation"};
  Solver             a(direct, law), b(sequenced, law);
  const SolveReport &ra   = a.run();
  const SolveReport &rb   = b.run();
  const double       diff = max_difference(a, b, direct);
  std::cout << "sequencing: path " << rb.path << "; " << rb.sequencing_levels
            << " levels, newton " << rb.newton_iterations << ", continuation "
            << rb.continuation_steps << ", " << rb.wall_seconds
            << " s; direct: " << ra.path << ", newton " << ra.newton_iterations
            << ", " << ra.wall_seconds << " s; max |diff|/Omega " << diff
            << "\n";
  REQUIRE(rb.converged);
  CHECK_THAT(rb.path,
             Catch::StartsWith("newton (") &&
               Catch::Contains("stalled) -> mesh sequencing [level 0: ") &&
               Catch::Contains("-> level 3 (") && !Catch::Contains("failed"));
  CHECK(rb.sequencing_levels == 4);
  CHECK(rb.n_cells == ra.n_cells);
  CHECK(diff < 1e-8);
}
