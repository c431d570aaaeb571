// The continuum solver (continuum/): the exact power-law Couette solution of DESIGN.md §5
// with its L2 convergence rates, and the Newton Jacobian against finite differences.
#include <catch2/catch.hpp>

#include <cmath>
#include <iostream>
#include <vector>

#include "calibration/laws.h"
#include "continuum/continuum.h"

using namespace shearband;
using namespace shearband::continuum;

namespace {

constexpr double pi = 3.14159265358979323846;

// A Couette cell with a traction-free bottom: omega depends on r only. Radius ratio 2
// (for n = 0.2 the profile (r/R_i)^(-10) still spans 3 decades), one coarse cell in z.
ProblemData couette(int degree, int refinements) {
  ProblemData d;
  d.geometry = GeometryType::couette;
  d.bottom = BottomType::free;
  d.R_i = 0.05;
  d.R_o = 0.10;
  d.R_s = 0.075;
  d.H = 0.0125;
  d.coarse_cell_size = 0.0125;  // 4 x 1 coarse cells
  d.Omega = 2 * pi * 0.02;
  d.pressure = [](double, double) { return 100.0; };
  d.degree = degree;
  d.refinements = refinements;
  d.regularisation = 1e-12;  // far below the smallest rate (~1e-3 1/s): no visible effect
  return d;
}

// omega/Omega = (1 - (r/R_i)^(-2/n)) / (1 - (R_o/R_i)^(-2/n))
double exact_couette(const ProblemData& d, double n, double r) {
  return d.Omega * (1 - std::pow(r / d.R_i, -2 / n)) / (1 - std::pow(d.R_o / d.R_i, -2 / n));
}

// A small split-bottom cell (the seed's radii, H = 24 mm), lithostatic pressure.
ProblemData split_bottom(int degree, int refinements) {
  ProblemData d;
  d.geometry = GeometryType::split_bottom;
  d.R_i = 0.0147;
  d.R_s = 0.085;
  d.R_o = 0.110;
  d.H = 0.024;
  d.Omega = 2 * pi * 0.02;
  d.pressure = [H = d.H](double, double z) { return 1200 * 9.81 * (H - z); };
  d.degree = degree;
  d.refinements = refinements;
  return d;
}

}  // namespace

TEST_CASE("continuum: power-law Couette against the exact solution, L2 rates for degree 1 and 2",
          "[continuum]") {
  for (const double n : {0.5, 0.2})
    for (const int degree : {1, 2}) {
      const law::Law law = law::PowerLaw{0.4, 1.0, n};
      std::vector<double> errors;
      const int first = 1, last = degree == 1 ? 4 : 3;
      for (int level = first; level <= last; ++level) {
        const ProblemData d = couette(degree, level);
        Solver solver(d, law);
        const SolveReport& rep = solver.run();
        REQUIRE(rep.converged);
        const double e = solver.l2_error([&](double r, double) { return exact_couette(d, n, r); });
        errors.push_back(e / d.Omega);
        std::cout << "couette n=" << n << " degree " << degree << " refinements " << level << ": " << rep.n_dofs
                  << " dofs, L2 error/Omega " << e / d.Omega << ", newton " << rep.newton_iterations << " ("
                  << rep.path << "), |R| " << rep.final_residual << "\n";
      }
      for (std::size_t k = 1; k < errors.size(); ++k) {
        const double rate = std::log2(errors[k - 1] / errors[k]);
        INFO("n = " << n << ", degree " << degree << ", level " << first + k << ": rate " << rate);
        std::cout << "  rate " << rate << "\n";
        // h^(k+1) in L2; the last level must be in the asymptotic range within 0.15
        if (k + 1 == errors.size()) CHECK(rate > degree + 1 - 0.15);
        CHECK(rate > degree + 1 - 0.6);
      }
      // and the finest error is small in absolute terms
      CHECK(errors.back() < (degree == 1 ? 2e-4 : 2e-5));
    }
}

TEST_CASE("continuum: Newton Jacobian against central differences of the residual", "[continuum]") {
  const std::vector<law::Law> laws = {
      law::PowerLaw{0.4, 1.0, 0.3},
      law::StretchedExponential{{law::YieldSurface::Form::exponential, 0.3, 0, 0.1, 150.0}, 0.5, 0.45, 10.0},
      law::MuOfI{0.38, 0.64, 0.279, 2.2e-3, 2000.0},
      law::RateIndependent{{law::YieldSurface::Form::linear, 0.3, 1e-4, 0, 1}},
  };
  for (const auto& law : laws)
    for (const int degree : {1, 2}) {
      Solver solver(split_bottom(degree, 1), law);
      solver.set_initial_guess();  // the linear start: a non-trivial, non-uniform gradient field
      const double error = solver.jacobian_fd_error(7);
      INFO(law::model_name(law) << ", degree " << degree << ": max |Jv - FD| / max |Jv| = " << error);
      std::cout << "jacobian " << law::model_name(law) << " degree " << degree << ": " << error << "\n";
      CHECK(error < 1e-6);
    }
}
