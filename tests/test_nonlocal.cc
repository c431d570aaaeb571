// The nonlocal fluidity model (Henann & Kamrin 2013) in the continuum solver: the coupled
// Jacobian against finite differences, the local limit A -> 0, and the glass-bead case
// A = 0.48 on the seed geometry.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <iostream>
#include <vector>

#include "calibration/laws.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "continuum/continuum.h"
#include "continuum_fixtures.h"

using namespace shearband;
using namespace shearband::continuum;

namespace {

constexpr double pi = 3.14159265358979323846;

// Glass beads (DESIGN §4): mu_s = 0.3819, b = 0.9377, A = 0.48; d = 2.2 mm (the seed's
// particles), rho_s = 2500 kg/m^3.
law::NonlocalFluidity glass(double A) { return law::NonlocalFluidity{0.3819, 0.9377, A, 2.2e-3, 2500.0}; }

// Couette cell, traction-free bottom, constant p: omega(r) only. The band sits at the inner
// (resting) wall, where mu = T / (p r^2) is largest.
ProblemData couette(int degree, int refinements) {
  ProblemData d;
  d.geometry = GeometryType::couette;
  d.bottom = BottomType::free;
  d.R_i = 0.05;
  d.R_o = 0.10;
  d.R_s = 0.075;
  d.H = 0.003125;
  d.coarse_cell_size = 0.003125;  // 16 x 1 coarse cells: omega(r) needs no resolution in z
  d.Omega = 2 * pi * 0.02;
  d.pressure = [](double, double) { return 100.0; };
  d.degree = degree;
  d.refinements = refinements;
  return d;
}

ProblemData split_bottom(int degree, int refinements) { return test::split_bottom_seed(degree, refinements); }

std::vector<double> radii(const ProblemData& d, int n) {
  std::vector<double> r;
  for (int k = 0; k < n; ++k) r.push_back(d.R_i + (k + 0.5) * (d.R_o - d.R_i) / n);
  return r;
}

}  // namespace

// The band width at the top sample row: the erf fit of the shared fitter on a 60 x 12 grid.
double surface_width(const Solver& solver, const ProblemData& d) {
  std::vector<double> z;
  for (int k = 0; k < 12; ++k) z.push_back((k + 0.5) * d.H / 12);
  FieldsData f = solver.sample(radii(d, 60), z);
  f.fit_bands();
  for (std::size_t k = f.band_z.size(); k-- > 0;)
    if (std::isfinite(f.band_W[k])) return f.band_W[k];
  return NAN;
}

TEST_CASE("nonlocal: coupled Jacobian, the local limit A -> 0, glass beads A = 0.48 on the seed cell", "[nonlocal]") {
  SECTION("the Jacobian of [R_omega; R_u] against central differences") {
    for (const int degree : {1, 2}) {
      Solver solver(split_bottom(degree, 1), glass(0.48));
      solver.set_initial_guess();  // linear omega, ln g from the local limit: non-uniform fields
      const double e = solver.nonlocal_jacobian_fd_error(3);
      std::cout << "nonlocal jacobian degree " << degree << ": max |Jv - FD| / max |Jv| = " << e << "\n";
      CHECK(e < 1e-6);  // measured 7.3e-10 (Q1), 2.3e-10 (Q2)
    }
  }
  SECTION("Couette: omega approaches the local limit mu = mu_s + b I as A falls") {
    const ProblemData d = couette(2, 2);
    Solver local(d, glass(0.0));  // A = 0: the omega problem alone with mu = mu_s + b I
    REQUIRE(local.run().converged);
    const auto r = radii(d, 200);
    std::vector<double> diffs;
    for (const double A : {0.2, 0.05}) {
      Solver s(d, glass(A));
      const SolveReport rep = s.run();
      REQUIRE(rep.converged);
      double diff = 0;
      for (const double x : r) diff = std::max(diff, std::abs(s.omega(x, 0.5 * d.H) - local.omega(x, 0.5 * d.H)));
      std::cout << "nonlocal Couette A = " << A << ": " << rep.path << "; |R_omega| " << rep.final_residual
                << ", |R_u| " << rep.final_residual_fluidity << "; max |omega - omega_local|/Omega = "
                << diff / d.Omega << "; " << rep.wall_seconds << " s\n";
      diffs.push_back(diff / d.Omega);
    }
    CHECK(diffs[1] < 0.75 * diffs[0]);  // measured 0.464 (A = 0.2) -> 0.213 (A = 0.05)
  }
  SECTION("seed cell, A = 0.48: converges, the surface band is wider than the local one") {
    const ProblemData d = split_bottom(2, 3);
    Solver local(d, glass(0.0));
    REQUIRE(local.run().converged);
    Solver s(d, glass(0.48));
    const SolveReport rep = s.run();
    REQUIRE(rep.converged);
    const double W_local = surface_width(local, d), W = surface_width(s, d);
    std::cout << "nonlocal seed A = 0.48: " << rep.path << "; " << rep.nonlocal_iterations << " coupled iterations, |R_omega| "
              << rep.final_residual << ", |R_u| " << rep.final_residual_fluidity << ", " << rep.wall_seconds
              << " s; surface W = " << W << " m, local W = " << W_local << " m\n";
    REQUIRE(std::isfinite(W));
    REQUIRE(std::isfinite(W_local));
    CHECK(W > W_local);
    CHECK(s.fluidity(0.05, 0.01) > 0);
  }
}
