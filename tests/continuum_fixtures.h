// Problems shared by the continuum tests.
#pragma once

#include <cmath>

#include "continuum/continuum.h"

namespace shearband::test {

// The seed's split-bottom cell at H = 24 mm, lithostatic pressure with rho_b = 1200 kg/m^3.
inline continuum::ProblemData split_bottom_seed(int degree, int refinements) {
  continuum::ProblemData d;
  d.geometry = GeometryType::split_bottom;
  d.R_i = 0.0147;
  d.R_s = 0.085;
  d.R_o = 0.110;
  d.H = 0.024;
  d.Omega = 2 * M_PI * 0.02;
  d.pressure = [H = d.H](double, double z) { return 1200 * 9.81 * (H - z); };
  d.degree = degree;
  d.refinements = refinements;
  return d;
}

// The Couette cell R_i = 50 mm, R_o = 100 mm, traction-free bottom, constant p = 100 Pa:
// omega depends on r only, so one coarse cell of size H in z (R_o - R_i = 50 mm across).
inline continuum::ProblemData couette_cell(int degree, int refinements, double H) {
  continuum::ProblemData d;
  d.geometry = GeometryType::couette;
  d.bottom = BottomType::free;
  d.R_i = 0.05;
  d.R_o = 0.10;
  d.R_s = 0.075;
  d.H = H;
  d.coarse_cell_size = H;
  d.Omega = 2 * M_PI * 0.02;
  d.pressure = [](double, double) { return 100.0; };
  d.degree = degree;
  d.refinements = refinements;
  return d;
}

}  // namespace shearband::test
