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

}  // namespace shearband::test
