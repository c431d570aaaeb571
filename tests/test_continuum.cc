// The continuum solver (continuum/): the exact power-law Couette solution of
// DESIGN.md §5 with its L2 convergence rates, and the Newton Jacobian against
// finite differences.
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

#include "app/cli.h"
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

  constexpr double pi = 3.14159265358979323846;

  // A Couette cell with a traction-free bottom: omega depends on r only. Radius
  // ratio 2 (for n = 0.2 the profile (r/R_i)^(-10) still spans 3 decades), one
  // coarse cell in z.
  ProblemData
  couette(int degree, int refinements)
  {
    ProblemData d =
      test::couette_cell(degree, refinements, 0.0125); // 4 x 1 coarse cells
    d.regularisation =
      1e-12; // far below the smallest rate (~1e-3 1/s): no visible effect
    return d;
  }

  // omega/Omega = (1 - (r/R_i)^(-2/n)) / (1 - (R_o/R_i)^(-2/n))
  double
  exact_couette(const ProblemData &d, double n, double r)
  {
    return d.Omega * (1 - std::pow(r / d.R_i, -2 / n)) /
           (1 - std::pow(d.R_o / d.R_i, -2 / n));
  }

  ProblemData
  split_bottom(int degree, int refinements)
  {
    return test::split_bottom_seed(degree, refinements);
  }

} // namespace

TEST_CASE(
  "continuum: power-law Couette against the exact solution, L2 rates for degree 1 and 2",
  "[continuum]")
{
  for (const double n : {0.5, 0.2})
    for (const int degree : {1, 2})
      {
        const law::Law      law = law::PowerLaw{0.4, 1.0, n};
        std::vector<double> errors;
        const int           first = 1, last = degree == 1 ? 4 : 3;
        for (int level = first; level <= last; ++level)
          {
            const ProblemData  d = couette(degree, level);
            Solver             solver(d, law);
            const SolveReport &rep = solver.run();
            REQUIRE(rep.converged);
            const double e = solver.l2_error(
              [&](double r, double) { return exact_couette(d, n, r); });
            errors.push_back(e / d.Omega);
            std::cout << "couette n=" << n << " degree " << degree
                      << " refinements " << level << ": " << rep.n_dofs
                      << " dofs, L2 error/Omega " << e / d.Omega << ", newton "
                      << rep.newton_iterations << " (" << rep.path << "), |R| "
                      << rep.final_residual << "\n";
          }
        for (std::size_t k = 1; k < errors.size(); ++k)
          {
            const double rate = std::log2(errors[k - 1] / errors[k]);
            INFO("n = " << n << ", degree " << degree << ", level " << first + k
                        << ": rate " << rate);
            std::cout << "  rate " << rate << "\n";
            // h^(k+1) in L2; the last level must be in the asymptotic range
            // within 0.15
            if (k + 1 == errors.size())
              CHECK(rate > degree + 1 - 0.15);
            CHECK(rate > degree + 1 - 0.6);
          }
        // and the finest error is small in absolute terms
        CHECK(errors.back() < (degree == 1 ? 2e-4 : 2e-5));
      }
}

TEST_CASE(
  "continuum: Newton Jacobian against central differences of the residual",
  "[continuum]")
{
  const std::vector<law::Law> laws = {
    law::PowerLaw{0.4, 1.0, 0.3},
    law::StretchedExponential{
      {law::YieldSurface::Form::exponential, 0.3, 0, 0.1, 150.0},
      0.5,
      0.45,
      10.0},
    law::MuOfI{0.38, 0.64, 0.279, 2.2e-3, 2000.0},
    law::RateIndependent{{law::YieldSurface::Form::linear, 0.3, 1e-4, 0, 1}},
  };
  for (const auto &law : laws)
    for (const int degree : {1, 2})
      {
        Solver solver(split_bottom(degree, 1), law);
        solver.set_initial_guess(); // the linear start: a non-trivial,
                                    // non-uniform gradient field
        const double error = solver.jacobian_fd_error(7);
        INFO(law::model_name(law) << ", degree " << degree
                                  << ": max |Jv - FD| / max |Jv| = " << error);
        std::cout << "jacobian " << law::model_name(law) << " degree " << degree
                  << ": " << error << "\n";
        CHECK(error < 1e-6);
      }
}

namespace
{

  Scene
  small_scene(double H)
  {
    Scene s;
    s.name                   = "small";
    s.geometry.type          = GeometryType::split_bottom;
    s.geometry.fill_height   = H;
    s.drive.rotation_rate    = 0.02;
    s.continuum.degree       = 2;
    s.continuum.refinements  = 3;
    s.continuum.pressure     = PressureModel::lithostatic;
    s.continuum.bulk_density = 1200;
    return s;
  }

  const law::Law seed_law = law::StretchedExponential{
    {law::YieldSurface::Form::constant, 0.35, 0, 0, 1},
    0.5,
    0.45,
    10};

  // The fitted band at the highest bin centre below the fill height.
  std::pair<double, double>
  surface_band(const FieldsData &f)
  {
    for (std::size_t k = f.band_z.size(); k-- > 0;)
      if (std::isfinite(f.band_R_c[k]))
        return {f.band_R_c[k], f.band_W[k]};
    return {NAN, NAN};
  }

} // namespace

TEST_CASE(
  "continuum: predict writes prediction.h5 on the averaging grid; the surface band moves inward with H",
  "[continuum]")
{
  const std::string   dir = "test_continuum_predict";
  std::vector<double> centres;
  for (const double H : {0.012, 0.024, 0.036})
    {
      const Scene scene = small_scene(H);
      SolveReport rep;
      predict(scene, seed_law, dir, &rep);
      const FieldsData    f = read_fields(dir + "/prediction.h5");
      std::vector<double> r, z;
      shearband::averaging_grid(scene, r, z);
      REQUIRE(f.r == r);
      REQUIRE(f.z == z);
      CHECK(f.geometry == "split_bottom");
      CHECK(f.H == H);
      for (const char *name : {"omega",
                               "omega_over_Omega",
                               "v_phi",
                               "strain_rate",
                               "pressure",
                               "mu"})
        REQUIRE(f.fields.count(name));
      std::size_t inside = 0, outside = 0;
      for (std::size_t iz = 0; iz < f.n_z(); ++iz)
        for (std::size_t ir = 0; ir < f.n_r(); ++ir)
          {
            const double w = f.at("omega_over_Omega", iz, ir);
            if (f.z[iz] > H)
              {
                outside += std::isnan(w);
                continue;
              }
            ++inside;
            // the maximum principle of the convex problem: 0 <= omega <= Omega
            // (to roundoff)
            CHECK(w > -1e-9);
            CHECK(w < 1 + 1e-9);
            CHECK(f.at("v_phi", iz, ir) ==
                  Approx(f.r[ir] * f.at("omega", iz, ir)).epsilon(1e-12));
            CHECK(f.at("pressure", iz, ir) ==
                  Approx(1200 * 9.81 * (H - f.z[iz])).epsilon(1e-12));
          }
      CHECK(outside == (f.n_z() - inside / f.n_r()) * f.n_r()); // NaN above H
      const auto [R_c, W] = surface_band(f);
      std::cout << "predict H = " << H << " (H/R_s = " << H / 0.085
                << "): surface R_c = " << R_c << " m, W = " << W
                << " m; (R_s - R_c)/R_s = " << (0.085 - R_c) / 0.085
                << " (Fenistein (H/R_s)^2.5 = " << std::pow(H / 0.085, 2.5)
                << "); newton " << rep.newton_iterations << ", "
                << rep.wall_seconds << " s\n";
      REQUIRE(std::isfinite(R_c));
      CHECK(R_c < 0.085);
      CHECK(R_c > 0.0147);
      centres.push_back(R_c);
    }
  // inward, by more than a millimetre per step
  CHECK(centres[1] < centres[0] - 1e-3);
  CHECK(centres[2] < centres[1] - 1e-3);
  std::filesystem::remove_all(dir);
}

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
              split_bottom(2, 3),
              law::PowerLaw{0.4, 1.0, 0.05});
    hard_case("stretched exponential alpha = 0.05",
              split_bottom(2, 3),
              law::StretchedExponential{flat, 0.5, 0.05, 10});
  }
  SECTION(
    "rate independent: the minimum-dissipation limit, through continuation")
  {
    hard_case("rate independent",
              split_bottom(2, 3),
              law::RateIndependent{flat});
  }
  SECTION("fill height H/R_s = 0.8: the band closes below the surface")
  {
    ProblemData d = split_bottom(2, 3);
    d.H           = 0.8 * d.R_s;
    d.pressure = [H = d.H](double, double z) { return 1200 * 9.81 * (H - z); };
    // The dome: the surface turns with the outer ring (at H/R_s = 0.28 it is
    // nearly at rest there: 0.064).
    CHECK(hard_case("H/R_s = 0.8", d, seed_law).surface_mid > 0.5);
    CHECK(hard_case("H/R_s = 0.28", split_bottom(2, 3), seed_law).surface_mid <
          0.2);
  }
  SECTION("p -> 0 at the free surface with mu(I) (I -> infinity there)")
  {
    hard_case("mu(I), lithostatic p",
              split_bottom(2, 3),
              law::MuOfI{0.38, 0.64, 0.279, 2.2e-3, 2000.0});
  }
  SECTION("a mesh of 4 cells across with the slit singularity, degree 1 and 2")
  {
    for (const int degree : {1, 2})
      {
        ProblemData d      = split_bottom(degree, 0);
        d.coarse_cell_size = (d.R_o - d.R_i) / 4;
        // measured: undershoot 0.18 % (Q1); 4.4 % under, 5.2 % over (Q2) of
        // Omega on this mesh
        const SolveReport rep =
          hard_case("4 cells across, degree " + std::to_string(degree),
                    d,
                    seed_law,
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
              split_bottom(2, 3),
              law::StretchedExponential{
                {law::YieldSurface::Form::exponential, 0.3, 0, 0.1, 150.0},
                0.5,
                0.45,
                10});
  }
}

TEST_CASE(
  "continuum: manufactured solution with the r^2 weighting and a non-linear law, L2 rates",
  "[continuum]")
{
  // omega_m = Omega [x + 0.2 sin(pi x) cos(pi z / H)], x = (r - R_i)/(R_o -
  // R_i): d omega/dr > 0 everywhere (so the rate never vanishes), d omega/dz =
  // 0 at the free top z = H. Law: stretched exponential with exponential
  // mu_max(p), lithostatic p (p = 0 at the top).
  const law::Law law = law::StretchedExponential{
    {law::YieldSurface::Form::exponential, 0.3, 0, 0.1, 100.0}, 0.05, 0.45, 10};
  for (const int degree : {1, 2})
    {
      std::vector<double> errors;
      const int           first = 1, last = degree == 1 ? 4 : 3;
      for (int level = first; level <= last; ++level)
        {
          ProblemData d  = couette(degree, level);
          d.bottom       = BottomType::rough;
          d.H            = 0.025;
          const double L = d.R_o - d.R_i, H = d.H, W = d.Omega, R_i = d.R_i;
          d.pressure = [H](double, double z) { return 1200 * 9.81 * (H - z); };
          auto omega = [=](double r, double z) {
            const double x = (r - R_i) / L;
            return W * (x + 0.2 * std::sin(pi * x) * std::cos(pi * z / H));
          };
          auto grad = [=](double r, double z) {
            const double x = (r - R_i) / L;
            return std::array<double, 2>{
              W / L * (1 + 0.2 * pi * std::cos(pi * x) * std::cos(pi * z / H)),
              -W * 0.2 * std::sin(pi * x) * std::sin(pi * z / H) * pi / H};
          };
          // The flux 2 r p (r^2/4) mu(q) / q grad omega, written out here
          // independently of the solver.
          const double eps = 1e-3 * W;
          d.regularisation = eps;
          auto flux        = [=](double r, double z) {
            const auto   g = grad(r, z);
            const double q =
              std::sqrt(0.25 * r * r * (g[0] * g[0] + g[1] * g[1]) + eps * eps);
            const double p = 1200 * 9.81 * (H - z);
            const double c =
              2 * r * p * 0.25 * r * r * law::evaluate(law, q, p).mu / q;
            return std::array<double, 2>{c * g[0], c * g[1]};
          };
          // f = -div flux by central differences (step 1e-6 L: truncation
          // ~1e-12, rounding ~1e-10 relative)
          d.source = [=](double r, double z) {
            const double h = 1e-6 * L;
            return -((flux(r + h, z)[0] - flux(r - h, z)[0]) +
                     (flux(r, z + h)[1] - flux(r, z - h)[1])) /
                   (2 * h);
          };
          d.boundary_omega = omega;
          Solver             solver(d, law);
          const SolveReport &rep = solver.run();
          REQUIRE(rep.converged);
          errors.push_back(solver.l2_error(omega) / W);
          std::cout << "manufactured degree " << degree << " refinements "
                    << level << ": " << rep.n_dofs << " dofs, L2 error/Omega "
                    << errors.back() << ", newton " << rep.newton_iterations
                    << " (" << rep.path << ")\n";
        }
      for (std::size_t k = 1; k < errors.size(); ++k)
        {
          const double rate = std::log2(errors[k - 1] / errors[k]);
          INFO("degree " << degree << ", level " << first + k << ": rate "
                         << rate);
          std::cout << "  rate " << rate << "\n";
          if (k + 1 == errors.size())
            CHECK(rate > degree + 1 - 0.15);
          CHECK(rate > degree + 1 - 0.6);
        }
    }
}

TEST_CASE(
  "continuum: pressure = dem from a fields.h5 (bilinear between bin centres)",
  "[continuum]")
{
  const std::string dir = "test_continuum_dem_pressure";
  std::filesystem::create_directories(dir);
  Scene scene = small_scene(0.024);
  // A fields.h5 with a lithostatic p at its bin centres, NaN above the surface
  // (no material).
  FieldsData fields;
  shearband::averaging_grid(scene, fields.r, fields.z);
  fields.R_i = scene.geometry.inner_radius;
  fields.R_s = scene.geometry.split_radius;
  fields.R_o = scene.geometry.outer_radius;
  fields.H   = scene.geometry.fill_height;
  fields.add("pressure");
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r(); ++ir)
      if (fields.z[iz] < fields.H)
        fields.at("pressure", iz, ir) = 1200 * 9.81 * (fields.H - fields.z[iz]);
  write_fields(dir + "/fields.h5", fields);

  const FieldsData lithostatic = predict(scene, seed_law, dir);
  scene.continuum.pressure     = PressureModel::dem;
  SolveReport      rep;
  const FieldsData dem = predict(scene, seed_law, dir, &rep);
  REQUIRE(rep.converged);
  // At the bin centres the interpolant is the data itself.
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r(); ++ir)
      if (fields.z[iz] < fields.H)
        CHECK(dem.at("pressure", iz, ir) ==
              Approx(fields.at("pressure", iz, ir)).epsilon(1e-12));
  // Between the top centre and the surface the DEM p is held at its top value,
  // below the lowest centre at its lowest: the band moves by less than 0.5 mm.
  const auto a = surface_band(lithostatic), b = surface_band(dem);
  std::cout << "dem pressure: surface R_c " << b.first << " m (lithostatic "
            << a.first << "), W " << b.second << " m (" << a.second << ")\n";
  CHECK(std::abs(a.first - b.first) < 5e-4);
  CHECK(std::abs(a.second - b.second) < 5e-4);

  // Lithostatic with continuum/bulk density = 0: rho_b from the DEM density
  // below 0.8 H.
  fields.add("density");
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r(); ++ir)
      if (fields.z[iz] < fields.H)
        fields.at("density", iz, ir) =
          fields.z[iz] < 0.8 * fields.H ? 1300.0 : 900.0;
  write_fields(dir + "/fields.h5", fields);
  scene.continuum.pressure      = PressureModel::lithostatic;
  scene.continuum.bulk_density  = 0;
  const ProblemData from_fields = problem_data(scene, dir);
  CHECK(from_fields.pressure(0.05, 0.004) ==
        Approx(1300 * 9.81 * 0.02).epsilon(1e-12));
  CHECK_THAT(from_fields.pressure_description,
             Catch::Contains("mean DEM density"));
  CHECK(problem_data(scene, dir + "/nothing").pressure(0.05, 0.004) ==
        Approx(0.6 * scene.particles.density * 9.81 * 0.02).epsilon(1e-12));

  scene.continuum.pressure      = PressureModel::dem;
  scene.continuum.pressure_file = dir + "/none.h5";
  CHECK_THROWS_WITH(problem_data(scene, dir),
                    Catch::Contains("entry 'continuum/pressure file'"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("continuum: Kelly adaptive refinement", "[continuum]")
{
  SECTION(
    "Couette n = 0.2 (exact solution): the L2 error falls with every cycle")
  {
    const double n        = 0.2;
    double       previous = 1e300;
    for (int cycles = 0; cycles <= 3; ++cycles)
      {
        ProblemData d     = couette(1, 1);
        d.adaptive_cycles = cycles;
        Solver             solver(d, law::PowerLaw{0.4, 1.0, n});
        const SolveReport &rep = solver.run();
        REQUIRE(rep.converged);
        const double e = solver.l2_error([&](double r, double) {
          return exact_couette(d, n, r);
        }) / d.Omega;
        std::cout << "adaptive couette cycles " << cycles << ": " << rep.n_cells
                  << " cells, " << rep.n_dofs << " dofs, L2 error/Omega " << e
                  << "; " << rep.path << "\n";
        // p4est's fixed-number selection and 2:1 balance
        // (parallel::distributed::GridRefinement): measured ratios 0.26, 0.30,
        // 0.72
        CHECK(e < 0.75 * previous);
        previous = e;
      }
  }
  SECTION(
    "split bottom: cells concentrate at the slit, Newton continues on each mesh")
  {
    ProblemData d     = split_bottom(2, 2);
    d.adaptive_cycles = 3;
    Solver             solver(d, seed_law);
    const SolveReport &rep = solver.run();
    REQUIRE(rep.converged);
    std::cout << "adaptive split bottom: " << rep.n_cells << " cells, "
              << rep.n_dofs << " dofs, newton " << rep.newton_iterations << "; "
              << rep.path << "\n";
    CHECK(rep.n_cells > 64);
    CHECK(std::isfinite(solver.omega(d.R_s, 0.5 * d.H)));
  }
}


TEST_CASE("continuum: a Gmsh user mesh with boundary ids from physical tags",
          "[continuum]")
{
  const std::string path = "test_continuum_mesh.msh";
  const double      n    = 0.5;
  SECTION(
    "the Couette rectangle from a .msh gives the built-in mesh's solution")
  {
    test::write_msh(path, 0, 1, 2, 2);
    ProblemData built_in = couette(2, 3), user = couette(2, 3);
    user.mesh_file = path;
    Solver a(built_in, law::PowerLaw{0.4, 1.0, n}),
      b(user, law::PowerLaw{0.4, 1.0, n});
    a.run();
    const SolveReport &rep = b.run();
    CHECK(rep.n_cells == a.report().n_cells);
    const auto exact = [&](double r, double) {
      return exact_couette(built_in, n, r);
    };
    const double ea = a.l2_error(exact), eb = b.l2_error(exact);
    std::cout << "gmsh couette: L2 error/Omega " << eb / user.Omega
              << " (built-in mesh " << ea / built_in.Omega << ")\n";
    CHECK(eb == Approx(ea).epsilon(1e-8));
    CHECK(b.omega(0.07, 0.006) == Approx(exact(0.07, 0.0)).epsilon(1e-5));
  }
  SECTION("bad meshes are InputErrors naming continuum/mesh file")
  {
    ProblemData d = couette(1, 0);
    d.mesh_file   = path;
    test::write_msh(path, 0, 1, 5, 2);
    CHECK_THROWS_WITH(Solver(d, law::PowerLaw{0.4, 1.0, n}),
                      Catch::Contains("boundary id 5 is not allowed"));
    test::write_msh(path, 0, 1, 2, 2, -0.05);
    CHECK_THROWS_WITH(Solver(d, law::PowerLaw{0.4, 1.0, n}),
                      Catch::Contains("r > 0"));
    d.mesh_file = "no_such.msh";
    CHECK_THROWS_WITH(Solver(d, law::PowerLaw{0.4, 1.0, n}),
                      Catch::Contains("entry 'continuum/mesh file'"));
  }
  std::remove(path.c_str());
}

namespace
{

  // The minimum-dissipation surface of a rate-independent material (Unger et
  // al. 2004) with constant mu and p = rho g (H - z): the curve r(z) from the
  // slit (R_s, 0) to the surface that minimises the transmitted torque int mu p
  // r^2 ds ~ int (H - z) r^2 sqrt(1 + r'^2) dz, as r = R_s + sum_j a_j (z/H)^j
  // (j = 1..3), by Nelder-Mead; trapezoids on 400 intervals.
  struct MinimumDissipation
  {
    double              R_s, H;
    std::vector<double> a = std::vector<double>(3, 0.0);
    double
    r(double z) const
    {
      double s = R_s, t = z / H, power = t;
      for (const double c : a)
        {
          s += c * power;
          power *= t;
        }
      return s;
    }
    double
    torque(const std::vector<double> &coefficients)
    {
      a             = coefficients;
      const int n   = 400;
      double    sum = 0;
      for (int k = 0; k < n; ++k)
        {
          const double z0 = H * k / n, z1 = H * (k + 1) / n, r0 = r(z0),
                       r1 = r(z1), rm = 0.5 * (r0 + r1);
          sum += (H - 0.5 * (z0 + z1)) * rm * rm * std::hypot(z1 - z0, r1 - r0);
        }
      return sum;
    }
    void
    minimise()
    {
      const int                        n = 3;
      std::vector<std::vector<double>> x(n + 1, std::vector<double>(n, 0.0));
      for (int i = 0; i < n; ++i)
        x[i + 1][i] = -0.01;
      std::vector<double> f(n + 1);
      for (int i = 0; i <= n; ++i)
        f[i] = torque(x[i]);
      for (int it = 0; it < 4000; ++it)
        {
          std::vector<int> order(n + 1);
          for (int i = 0; i <= n; ++i)
            order[i] = i;
          std::sort(order.begin(), order.end(), [&](int p, int q) {
            return f[p] < f[q];
          });
          const int best = order[0], worst = order[n], second = order[n - 1];
          std::vector<double> centre(n, 0.0);
          for (int i = 0; i <= n; ++i)
            if (i != worst)
              for (int j = 0; j < n; ++j)
                centre[j] += x[i][j] / n;
          auto along = [&](double s) {
            std::vector<double> y(n);
            for (int j = 0; j < n; ++j)
              y[j] = centre[j] + s * (x[worst][j] - centre[j]);
            return y;
          };
          const auto   reflected = along(-1.0);
          const double fr        = torque(reflected);
          if (fr < f[best])
            {
              const auto   expanded = along(-2.0);
              const double fe       = torque(expanded);
              x[worst]              = fe < fr ? expanded : reflected;
              f[worst]              = std::min(fe, fr);
            }
          else if (fr < f[second])
            {
              x[worst] = reflected;
              f[worst] = fr;
            }
          else
            {
              const auto   contracted = along(0.5);
              const double fc         = torque(contracted);
              if (fc < f[worst])
                {
                  x[worst] = contracted;
                  f[worst] = fc;
                }
              else
                {
                  for (int i = 0; i <= n; ++i)
                    if (i != best)
                      {
                        for (int j = 0; j < n; ++j)
                          x[i][j] = 0.5 * (x[i][j] + x[best][j]);
                        f[i] = torque(x[i]);
                      }
                }
            }
        }
      int best = 0;
      for (int i = 1; i <= n; ++i)
        if (f[i] < f[best])
          best = i;
      torque(x[best]);
    }
  };

} // namespace

TEST_CASE(
  "continuum: the rate-independent band approaches the minimum-dissipation surface",
  "[continuum]")
{
  const law::Law law =
    law::RateIndependent{{law::YieldSurface::Form::constant, 0.35, 0, 0, 1}};
  for (const double H : {0.024, 0.036})
    {
      MinimumDissipation md{0.085, H};
      md.minimise();
      ProblemData d = split_bottom(2, 3);
      d.H           = H;
      d.pressure    = [H](double, double z) { return 1200 * 9.81 * (H - z); };
      d.adaptive_cycles = 2;
      Solver             solver(d, law);
      const SolveReport &rep = solver.run();
      REQUIRE(rep.converged);
      // The band centre (omega = Omega/2) at two heights, by bisection in r.
      for (const double fraction : {0.5, 0.9})
        {
          const double z  = fraction * H;
          double       lo = d.R_i + 1e-6, hi = d.R_o - 1e-6;
          for (int k = 0; k < 50; ++k)
            {
              const double mid = 0.5 * (lo + hi);
              (solver.omega(mid, z) < 0.5 * d.Omega ? lo : hi) = mid;
            }
          const double fe = 0.5 * (lo + hi), curve = md.r(z);
          std::cout << "minimum dissipation H = " << H << ", z = " << z
                    << ": FE R_c = " << fe << " m, curve " << curve
                    << " m (difference " << fe - curve << " m); " << rep.n_cells
                    << " cells, newton " << rep.newton_iterations << ", "
                    << rep.wall_seconds << " s\n";
          CHECK(std::abs(fe - curve) <
                2.5e-4); // measured 0.04-0.08 mm, band width ~ the cell size
        }
    }
}

TEST_CASE("continuum: shearband predict on the command line",
          "[continuum][cli]")
{
  const std::string dir = "test_continuum_cli";
  std::filesystem::create_directories(dir);
  {
    std::ofstream scene(dir + "/s.prm");
    scene
      << "subsection geometry\n set fill height = 0.024\nend\nsubsection continuum\n set refinements = 2\nend\n";
    std::ofstream law(dir + "/law.json");
    law
      << R"({"model": "power_law", "parameters": {"mu_ref": 0.4, "gamma_dot_ref": 1.0, "n": 0.3}})";
  }
  std::ostringstream out, err;
  const int          status = cli::run(
    {"predict", dir + "/s.prm", "--law", dir + "/law.json", "-o", dir + "/out"},
    out,
    err);
  INFO(out.str() << err.str());
  REQUIRE(status == 0);
  CHECK_THAT(out.str(),
             Catch::Contains("shearband predict: power_law, lithostatic"));
  CHECK_THAT(out.str(), Catch::Contains("R_c = "));
  const FieldsData f = read_fields(dir + "/out/prediction.h5");
  CHECK(f.source.find("shearband predict") == 0);
  CHECK(f.fields.count("omega_over_Omega"));
  CHECK(std::filesystem::exists(dir + "/out/prediction.pvd"));
  CHECK(std::filesystem::exists(dir + "/out/prediction.vtu"));
  // continuum/pressure = dem without a fields.h5: exit 2, and nothing written
  std::ostringstream out2, err2;
  CHECK(cli::run({"predict",
                  dir + "/s.prm",
                  "--law",
                  dir + "/law.json",
                  "-o",
                  dir + "/dem",
                  "--set",
                  "continuum/pressure=dem"},
                 out2,
                 err2) == 2);
  CHECK_THAT(err2.str(), Catch::Contains("continuum/pressure file"));
  CHECK_FALSE(std::filesystem::exists(dir + "/dem"));
  // the nonlocal model: solved, the coupled stage in the reported path, g in
  // prediction.h5
  {
    std::ofstream law(dir + "/nonlocal.json");
    law
      << R"({"model": "nonlocal_fluidity", "parameters": {"mu_s": 0.3819, "b": 0.9377, "A": 0.48, "d": 0.0022, "rho_p": 2000}})";
  }
  std::ostringstream out3, err3;
  // 3 refinements (h = 3 mm, xi ~ 2.4 mm): on the 2-refinement mesh (h = 6 mm)
  // Newton stalls (measured)
  const int status3 = cli::run({"predict",
                                dir + "/s.prm",
                                "--law",
                                dir + "/nonlocal.json",
                                "-o",
                                dir + "/nl",
                                "--set",
                                "continuum/refinements=3"},
                               out3,
                               err3);
  INFO(out3.str() << err3.str());
  std::cout << out3.str();
  REQUIRE(status3 == 0);
  CHECK_THAT(out3.str(), Catch::Contains("nonlocal newton"));
  const FieldsData nl = read_fields(dir + "/nl/prediction.h5");
  REQUIRE(nl.fields.count("fluidity"));
  for (std::size_t iz = 0; iz < nl.n_z(); ++iz)
    for (std::size_t ir = 0; ir < nl.n_r(); ++ir)
      if (nl.z[iz] < nl.H)
        CHECK(nl.at("fluidity", iz, ir) >
              0); // g = e^u > 0 by construction, finite
  CHECK(nl.numbers.at("nonlocal_iterations") > 0);
  std::filesystem::remove_all(dir);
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
  const std::vector<Case> cases = {
    {"couette power law n = 0.5", couette(2, 3), law::PowerLaw{0.4, 1.0, 0.5}},
    {"seed split bottom, stretched exponential", split_bottom(2, 3), seed_law}};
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
    ProblemData d      = split_bottom(2, 3);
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
  const law::Law law    = law::PowerLaw{0.4, 1.0, 0.05};
  ProblemData    direct = split_bottom(2, 3), sequenced = split_bottom(2, 3);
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
