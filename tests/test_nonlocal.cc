// The nonlocal fluidity model (Henann & Kamrin 2013) in the continuum solver:
// the coupled Jacobian against finite differences, the local limit A -> 0, and
// the glass-bead case A = 0.48 on the seed geometry.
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

namespace
{

  constexpr double pi = 3.14159265358979323846;

  // Glass beads (DESIGN §4): mu_s = 0.3819, b = 0.9377, A = 0.48; d = 2.2 mm
  // (the seed's particles), rho_s = 2500 kg/m^3.
  law::NonlocalFluidity
  glass(double A)
  {
    return law::NonlocalFluidity{0.3819, 0.9377, A, 2.2e-3, 2500.0};
  }

  // Couette cell, traction-free bottom, constant p: omega(r) only. The band
  // sits at the inner (resting) wall, where mu = T / (p r^2) is largest.
  ProblemData
  couette(int degree, int refinements)
  {
    return test::couette_cell(
      degree,
      refinements,
      0.003125); // 16 x 1 coarse cells: omega(r) needs no resolution in z
  }

  ProblemData
  split_bottom(int degree, int refinements)
  {
    return test::split_bottom_seed(degree, refinements);
  }

  std::vector<double>
  radii(const ProblemData &d, int n)
  {
    std::vector<double> r;
    for (int k = 0; k < n; ++k)
      r.push_back(d.R_i + (k + 0.5) * (d.R_o - d.R_i) / n);
    return r;
  }

} // namespace

// The band width at the top sample row: the erf fit of the shared fitter on a
// 60 x 12 grid.
double
surface_width(const Solver &solver, const ProblemData &d)
{
  std::vector<double> z;
  for (int k = 0; k < 12; ++k)
    z.push_back((k + 0.5) * d.H / 12);
  FieldsData f = solver.sample(radii(d, 60), z);
  f.fit_bands();
  for (std::size_t k = f.band_z.size(); k-- > 0;)
    if (std::isfinite(f.band_W[k]))
      return f.band_W[k];
  return NAN;
}

TEST_CASE(
  "nonlocal: coupled Jacobian, the local limit A -> 0, glass beads A = 0.48 on the seed cell",
  "[nonlocal]")
{
  SECTION("the Jacobian of [R_omega; R_u] against central differences")
  {
    for (const int degree : {1, 2})
      {
        Solver solver(split_bottom(degree, 1), glass(0.48));
        solver.set_initial_guess(); // linear omega, ln g from the local limit:
                                    // non-uniform fields
        const double e = solver.nonlocal_jacobian_fd_error(3);
        std::cout << "nonlocal jacobian degree " << degree
                  << ": max |Jv - FD| / max |Jv| = " << e << "\n";
        CHECK(e < 1e-6); // measured 7.3e-10 (Q1), 2.3e-10 (Q2)
      }
  }
  SECTION(
    "Couette: omega approaches the local limit mu = mu_s + b I as A falls")
  {
    const ProblemData d = couette(2, 2);
    Solver            local(
      d, glass(0.0)); // A = 0: the omega problem alone with mu = mu_s + b I
    REQUIRE(local.run().converged);
    const auto          r = radii(d, 200);
    std::vector<double> diffs;
    for (const double A : {0.2, 0.05})
      {
        Solver            s(d, glass(A));
        const SolveReport rep = s.run();
        REQUIRE(rep.converged);
        double diff = 0;
        for (const double x : r)
          diff = std::max(diff,
                          std::abs(s.omega(x, 0.5 * d.H) -
                                   local.omega(x, 0.5 * d.H)));
        std::cout << "nonlocal Couette A = " << A << ": " << rep.path
                  << "; |R_omega| " << rep.final_residual << ", |R_u| "
                  << rep.final_residual_fluidity
                  << "; max |omega - omega_local|/Omega = " << diff / d.Omega
                  << "; " << rep.wall_seconds << " s\n";
        diffs.push_back(diff / d.Omega);
      }
    CHECK(diffs[1] <
          0.75 * diffs[0]); // measured 0.464 (A = 0.2) -> 0.213 (A = 0.05)
  }
  SECTION(
    "seed cell, A = 0.48: converges, the surface band is wider than the local one")
  {
    const ProblemData d = split_bottom(2, 3);
    Solver            local(d, glass(0.0));
    REQUIRE(local.run().converged);
    Solver            s(d, glass(0.48));
    const SolveReport rep = s.run();
    REQUIRE(rep.converged);
    const double W_local = surface_width(local, d), W = surface_width(s, d);
    std::cout << "nonlocal seed A = 0.48: " << rep.path << "; "
              << rep.nonlocal_iterations << " coupled iterations, |R_omega| "
              << rep.final_residual << ", |R_u| " << rep.final_residual_fluidity
              << ", " << rep.wall_seconds << " s; surface W = " << W
              << " m, local W = " << W_local << " m\n";
    REQUIRE(std::isfinite(W));
    REQUIRE(std::isfinite(W_local));
    CHECK(W > W_local);
    CHECK(s.fluidity(0.05, 0.01) > 0);
  }
}

namespace
{

  // The 1-D reference for the Couette cell with a traction-free bottom and
  // constant p (no z-dependence): torque balance gives tau = p C / r^2 exactly,
  // so mu(r) = C / r^2 is known for a given constant C and the fluidity
  // equation becomes LINEAR in g:
  //   (A d)^2 (1/r) (r g')' = |mu - mu_s|_delta (g - g_loc(mu, p) - g_min),  g'
  //   = 0 at R_i, R_o,
  // with the solver's regularisations (|.|_delta = sqrt((mu - mu_s)^2 +
  // delta^2), delta = 1e-3; g_min = eps / mu_s). Then gamma_dot = g mu, omega'
  // = 2 gamma_dot / r, omega(R_i) = 0, and C is found by bisection such that
  // omega(R_o) = Omega. Where mu < mu_s, g_loc = 0 and g decays from the band
  // like exp(-x / xi), xi = A d / sqrt(mu_s - mu). Finite volumes on 20,000
  // intervals (second order, error ~1e-8 of Omega here), a tridiagonal solve
  // per C.
  struct CouetteReference
  {
    law::NonlocalFluidity law;
    double                R_i, R_o, p, Omega, g_min;
    int                   n = 20000;
    std::vector<double>   r, g, omega;
    double                C = 0;

    double
    solve_for(double c)
    {
      const double h = (R_o - R_i) / n, L = (law.A * law.d) * (law.A * law.d);
      r.assign(n + 1, 0);
      std::vector<double> a(n + 1), b(n + 1), cc(n + 1), f(n + 1);
      for (int j = 0; j <= n; ++j)
        {
          r[j]            = R_i + j * h;
          const double mu = c / (r[j] * r[j]);
          const double S  = std::sqrt((mu - law.mu_s) * (mu - law.mu_s) + 1e-6);
          const double G  = law.g_loc(mu, p).value + g_min;
          // the control volume around node j: [r_j - h/2, r_j + h/2] cut to the
          // interval
          const double w     = (j == 0 || j == n) ? 0.5 * h : h;
          const double left  = j > 0 ? L * (r[j] - 0.5 * h) / h : 0,
                       right = j < n ? L * (r[j] + 0.5 * h) / h : 0;
          a[j]               = -left;
          cc[j]              = -right;
          b[j]               = left + right + S * r[j] * w;
          f[j]               = S * G * r[j] * w;
        }
      for (int j = 1; j <= n; ++j)
        { // Thomas
          const double m = a[j] / b[j - 1];
          b[j] -= m * cc[j - 1];
          f[j] -= m * f[j - 1];
        }
      g.assign(n + 1, 0);
      g[n] = f[n] / b[n];
      for (int j = n; j-- > 0;)
        g[j] = (f[j] - cc[j] * g[j + 1]) / b[j];
      omega.assign(n + 1, 0);
      for (int j = 1; j <= n; ++j)
        {
          auto rate = [&](int k) {
            return 2 * g[k] * c / (r[k] * r[k]) / r[k];
          }; // omega' = 2 g mu / r
          omega[j] = omega[j - 1] + 0.5 * h * (rate(j - 1) + rate(j));
        }
      return omega[n];
    }
    void
    solve()
    {
      double lo = 0.1 * law.mu_s * R_i * R_i, hi = 10 * law.mu_s * R_i * R_i;
      for (int k = 0; k < 100; ++k)
        {
          C                                = 0.5 * (lo + hi);
          (solve_for(C) < Omega ? lo : hi) = C;
        }
      solve_for(C);
    }
    double
    at(const std::vector<double> &v, double x) const
    { // linear interpolation
      const double s = (x - R_i) / (R_o - R_i) * n;
      const int    j = std::min(n - 1, std::max(0, int(s)));
      return v[j] + (s - j) * (v[j + 1] - v[j]);
    }
  };

} // namespace

TEST_CASE(
  "nonlocal: Couette against the 1-D reference with mu = C / r^2 and a linear fluidity equation",
  "[nonlocal]")
{
  for (const double A : {0.48, 0.2})
    {
      const ProblemData  d = couette(2, 2);
      Solver             solver(d, glass(A));
      const SolveReport &rep = solver.run();
      REQUIRE(rep.converged);
      const law::NonlocalFluidity law = glass(A);
      CouetteReference            ref{law,
                           d.R_i,
                           d.R_o,
                           100.0,
                           d.Omega,
                           1e-3 * d.Omega / law.mu_s,
                           20000,
                           {},
                           {},
                           {},
                           0};
      ref.solve();
      double d_omega = 0, d_log_g = 0;
      for (const double x : radii(d, 100))
        {
          d_omega = std::max(d_omega,
                             std::abs(solver.omega(x, 0.5 * d.H) -
                                      ref.at(ref.omega, x)));
          d_log_g = std::max(d_log_g,
                             std::abs(std::log(solver.fluidity(x, 0.5 * d.H) /
                                               ref.at(ref.g, x))));
        }
      d_omega /= d.Omega;
      // the creeping side: mu < mu_s beyond r_s = R_i sqrt(mu_i / mu_s); g
      // there against the decay length
      const double mu_i = ref.C / (d.R_i * d.R_i),
                   r_s  = d.R_i * std::sqrt(mu_i / law.mu_s);
      std::cout << "nonlocal Couette A = " << A
                << " vs 1-D reference: mu(R_i) = " << mu_i
                << ", mu = mu_s at r = " << r_s
                << " m; max |omega - omega_ref|/Omega = " << d_omega
                << ", max |ln g - ln g_ref| = " << d_log_g << "; " << rep.path
                << ", " << rep.wall_seconds << " s\n";
      CHECK(r_s > d.R_i);
      CHECK(r_s < d.R_o);
      // measured (Q2, 2 refinements, h = 0.39 mm): 6.2e-5 / 3.4e-4 (A =
      // 0.48), 2.3e-4 / 9.6e-4 (A = 0.2); 3 refinements: 1.1e-5
      // / 3.5e-5, 3.2e-5 / 9.6e-5 (the FE error, converging)
      CHECK(d_omega < 5e-4);
      CHECK(d_log_g < 3e-3);
    }
}

// The DEM's packing ends below the nominal fill height: its top bins are empty
// (NaN), and with p = 0 over whole cells there the Newton matrix was singular
// and every strategy failed (continuum/pressure = dem at H = 24 mm, issue #16).
// The floor of pressure_from_fields keeps a stress there.
TEST_CASE(
  "nonlocal: pressure = dem with empty bins below the fill height converges",
  "[nonlocal]")
{
  ProblemData d = split_bottom(2, 3);
  FieldsData  f;
  for (double r = d.R_i + 1.25e-3; r < d.R_o; r += 2.5e-3)
    f.r.push_back(r);
  for (double z = 1.35e-3; z < 1.3 * d.H; z += 2.7e-3)
    f.z.push_back(z);
  f.add("pressure");
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir)
      if (f.z[iz] < d.H)
        f.at("pressure", iz, ir) = 1200 * 9.81 * (d.H - f.z[iz]);
  // The pattern of the quick scene at H = 24 mm: the surface falls towards the
  // inner wall, the top two rows are empty there (12.5 mm and 35 mm from the
  // wall).
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir)
      {
        const double from_wall = f.r[ir] - d.R_i, below = d.H - f.z[iz];
        if ((below < 4e-3 && from_wall < 12.5e-3) ||
            (below < 1.5e-3 && from_wall < 35e-3))
          f.at("pressure", iz, ir) = NAN;
      }
  d.pressure = pressure_from_fields(f);
  Solver            s(d, law::NonlocalFluidity{0.1, 10.0, 0.2, 2.2e-3, 2000.0});
  const SolveReport rep = s.run();
  std::cout << "nonlocal with empty surface bins: " << rep.path << "\n";
  CHECK(rep.converged);
  CHECK(std::isfinite(s.omega(0.08, d.H - 1e-3)));
}
