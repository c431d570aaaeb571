// Problems shared by the continuum tests.
#pragma once

#include <cmath>
#include <fstream>
#include <string>

#include "calibration/laws.h"
#include "continuum/continuum.h"

namespace shearband::test
{

  // The seed's split-bottom cell at H = 24 mm, lithostatic pressure with rho_b
  // = 1200 kg/m^3.
  inline continuum::ProblemData
  split_bottom_seed(int degree, int refinements)
  {
    continuum::ProblemData d;
    d.geometry = GeometryType::split_bottom;
    d.R_i      = 0.0147;
    d.R_s      = 0.085;
    d.R_o      = 0.110;
    d.H        = 0.024;
    d.Omega    = 2 * M_PI * 0.02;
    d.pressure = [H = d.H](double, double z) { return 1200 * 9.81 * (H - z); };
    d.degree   = degree;
    d.refinements = refinements;
    return d;
  }

  // A stretched exponential near the seed's (mu_s = 0.35, alpha = 0.5).
  inline law::Law
  seed_law()
  {
    return law::StretchedExponential{
      {law::YieldSurface::Form::constant, 0.35, 0, 0, 1}, 0.5, 0.45, 10};
  }

  // The Couette cell R_i = 50 mm, R_o = 100 mm, traction-free bottom, constant
  // p = 100 Pa: omega depends on r only, so one coarse cell of size H in z (R_o
  // - R_i = 50 mm across).
  inline continuum::ProblemData
  couette_cell(int degree, int refinements, double H)
  {
    continuum::ProblemData d;
    d.geometry         = GeometryType::couette;
    d.bottom           = BottomType::free;
    d.R_i              = 0.05;
    d.R_o              = 0.10;
    d.R_s              = 0.075;
    d.H                = H;
    d.coarse_cell_size = H;
    d.Omega            = 2 * M_PI * 0.02;
    d.pressure         = [](double, double) { return 100.0; };
    d.degree           = degree;
    d.refinements      = refinements;
    return d;
  }

  // The Couette cell with a power law, for its exact solution: radius ratio 2
  // (for n = 0.2 the profile (r/R_i)^(-10) still spans 3 decades), 4 x 1
  // coarse cells, a regularisation far below the smallest rate (~1e-3 1/s).
  inline continuum::ProblemData
  couette_power_law_cell(int degree, int refinements)
  {
    continuum::ProblemData d = couette_cell(degree, refinements, 0.0125);
    d.regularisation         = 1e-12;
    return d;
  }

  // Its exact omega(r) for mu = mu_0 (gamma_dot)^n at constant p:
  // omega/Omega = (1 - (r/R_i)^(-2/n)) / (1 - (R_o/R_i)^(-2/n)).
  inline double
  exact_couette_omega(const continuum::ProblemData &d, double n, double r)
  {
    return d.Omega * (1 - std::pow(r / d.R_i, -2 / n)) /
           (1 - std::pow(d.R_o / d.R_i, -2 / n));
  }

  // A Gmsh 2.2 mesh of the Couette test rectangle: 4 x 1 quads, lines tagged
  // (inner, outer, bottom, top) = the given ids; r0 shifts the radii (r0 =
  // -0.05 puts the inner wall at r = 0).
  inline void
  write_msh(const std::string &path,
            int                inner,
            int                outer,
            int                bottom,
            int                top,
            double             r0 = 0.0)
  {
    std::ofstream f(path);
    f << "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n10\n";
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 5; ++i)
        f << 1 + i + 5 * j << " " << r0 + 0.05 + 0.0125 * i << " " << 0.0125 * j
          << " 0\n";
    f << "$EndNodes\n$Elements\n14\n";
    int id = 1;
    for (int i = 0; i < 4; ++i)
      f << id++ << " 3 2 7 1 " << 1 + i << " " << 2 + i << " " << 7 + i << " "
        << 6 + i << "\n";
    for (int i = 0; i < 4; ++i)
      f << id++ << " 1 2 " << bottom << " 2 " << 1 + i << " " << 2 + i << "\n";
    for (int i = 0; i < 4; ++i)
      f << id++ << " 1 2 " << top << " 3 " << 6 + i << " " << 7 + i << "\n";
    f << id++ << " 1 2 " << inner << " 4 1 6\n";
    f << id++ << " 1 2 " << outer << " 5 5 10\n";
    f << "$EndElements\n";
  }

} // namespace shearband::test
