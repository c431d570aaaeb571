// The continuum solver (continuum/) against exact solutions: the power-law
// Couette solution of DESIGN.md §5 and a manufactured solution with their L2
// rates, the Newton Jacobian against finite differences, adaptive refinement,
// a Gmsh mesh, and the rate-independent band against the minimum-dissipation
// surface. The solver strategies: test_continuum_solvers.cc; prediction files
// and the command line: test_predict.cc.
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

#include "calibration/laws.h"
#include "common/errors.h"
#include "continuum/continuum.h"
#include "continuum_fixtures.h"

using namespace shearband;
using namespace shearband::continuum;
namespace
{

  constexpr double pi = 3.14159265358979323846;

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
            const ProblemData  d = test::couette_power_law_cell(degree, level);
            Solver             solver(d, law);
            const SolveReport &rep = solver.run();
            REQUIRE(rep.converged);
            const double e = solver.l2_error([&](double r, double) {
              return test::exact_couette_omega(d, n, r);
            });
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
        Solver solver(test::split_bottom_seed(degree, 1), law);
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
          ProblemData d  = test::couette_power_law_cell(degree, level);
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

TEST_CASE("continuum: Kelly adaptive refinement", "[continuum]")
{
  SECTION(
    "Couette n = 0.2 (exact solution): the L2 error falls with every cycle")
  {
    const double n        = 0.2;
    double       previous = 1e300;
    for (int cycles = 0; cycles <= 3; ++cycles)
      {
        ProblemData d     = test::couette_power_law_cell(1, 1);
        d.adaptive_cycles = cycles;
        Solver             solver(d, law::PowerLaw{0.4, 1.0, n});
        const SolveReport &rep = solver.run();
        REQUIRE(rep.converged);
        const double e = solver.l2_error([&](double r, double) {
          return test::exact_couette_omega(d, n, r);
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
    ProblemData d     = test::split_bottom_seed(2, 2);
    d.adaptive_cycles = 3;
    Solver             solver(d, test::seed_law());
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
    ProblemData built_in = test::couette_power_law_cell(2, 3),
                user     = test::couette_power_law_cell(2, 3);
    user.mesh_file       = path;
    Solver a(built_in, law::PowerLaw{0.4, 1.0, n}),
      b(user, law::PowerLaw{0.4, 1.0, n});
    a.run();
    const SolveReport &rep = b.run();
    CHECK(rep.n_cells == a.report().n_cells);
    const auto exact = [&](double r, double) {
      return test::exact_couette_omega(built_in, n, r);
    };
    const double ea = a.l2_error(exact), eb = b.l2_error(exact);
    std::cout << "gmsh couette: L2 error/Omega " << eb / user.Omega
              << " (built-in mesh " << ea / built_in.Omega << ")\n";
    CHECK(eb == Approx(ea).epsilon(1e-8));
    CHECK(b.omega(0.07, 0.006) == Approx(exact(0.07, 0.0)).epsilon(1e-5));
  }
  SECTION("bad meshes are InputErrors naming continuum/mesh file")
  {
    ProblemData d = test::couette_power_law_cell(1, 0);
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
      ProblemData d = test::split_bottom_seed(2, 3);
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
