// Synthetic fields files from a known law, for the calibration tests and the
// benchmark.
//
// A ring cell (rz) of n_r x n_z bins, z up to 1.2 H (bins above H have no data,
// like the DEM's); in every bin the strain rate is drawn log-uniformly in
// [gamma_dot_min, gamma_dot_max] (independent of p, so that the rate and
// pressure dependences are separable), p falls linearly from p_bottom at z = 0
// to p_top at z = H, and
//   mu = law(gamma_dot, p) + N(0, mu_noise^2)              (mu_stderr =
//   mu_noise) a  = a_lb(gamma_dot) (1 + a_scatter X),  X ~ Exp(1)    (the lower
//   bound, scattered up)
// with a_lb = a_max [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)] of
// `anisotropy`. The tau quantile of a at a given rate is then a_lb (1 -
// a_scatter ln(1 - tau)): the same gamma_dot_0 and alpha, a_max scaled.
#pragma once

#include <string>

#include "calibration/evolution.h"
#include "calibration/laws.h"
#include "common/fields_file.h"

namespace shearband::calibration
{

  struct SyntheticOptions
  {
    std::size_t n_r = 24, n_z = 16;
    double      R_i = 0.0147, R_s = 0.085, R_o = 0.11, H = 0.04;
    double      d_mean = 0.0022, rho_p = 2000, Omega = 0.0628;
    double      gamma_dot_min = 1e-3, gamma_dot_max = 10;
    double      p_bottom = 600, p_top = 20;
    double      mu_noise  = 0.01;
    bool        mu_stderr = true; // write mu_stderr = mu_noise
    double      a_scatter = 0.1;
    double      a_max = 0.4, a_gamma_dot_0 = 0.05,
           a_alpha = 0.5; // the anisotropy's lower bound
    unsigned seed  = 1;
  };

  FieldsData
  synthetic_fields(const law::Law &law, const SyntheticOptions &options);

  // A manufactured solution of the nonlocal fluidity model (Henann & Kamrin
  // 2013) on the same grid and pressure: a band-like fluidity whose centre
  // moves inward with height,
  //   g(r, z) = g_0 [floor + exp(-u^2)],  u = (r - R_c(z)) / width,  R_c(z) =
  //   R_s - slope z,
  // with its Laplacian in closed form, (1/r) d/dr (r dg/dr) + d2g/dz2 =
  //   g_0 exp(-u^2) [(4u^2 - 2)(1 + slope^2) / width^2 - 2u / (width r)],
  // and in every bin the mu that solves xi(mu)^2 lap g = g - g_loc(mu, p) for
  // the law's mu_s, b, A (nonlocal_mu), gamma_dot = g mu. Then mu gets N(0,
  // mu_noise^2) (mu_stderr = mu_noise) and anisotropy = mu; gamma_dot is exact.
  struct NonlocalBand
  {
    double g_0   = 2.0;   // 1/s
    double floor = 0.05;  // the creeping background, relative to g_0
    double width = 0.012; // m
    double slope = 0.8;   // -dR_c/dz
  };
  FieldsData
  synthetic_nonlocal_fields(const law::NonlocalFluidity &law,
                            const SyntheticOptions      &options,
                            const NonlocalBand          &band = {});

  // The mu of one bin: the root of (mu - mu_s)(g - g_loc(mu, p)) = A^2 d^2 lap
  // g, i.e. of the fluidity equation times |mu - mu_s|. lap g < 0: the one root
  // above g_loc^-1(g) (mu > mu_s). lap g >= 0: the root between the maximum of
  // the left side and g_loc^-1(g), the branch continuous with lap g < 0, when
  // the maximum reaches A^2 d^2 lap g; else the creeping root mu = mu_s - A^2
  // d^2 lap g / g < mu_s. Throws std::invalid_argument when g >=
  // sqrt(p/rho_p)/(b d) (no mu has g_loc = g) or the creeping root is not
  // positive.
  double
  nonlocal_mu(const law::NonlocalFluidity &law,
              double                       g,
              double                       laplacian,
              double                       p);

  // Adds /transient/{time, strain_rate, anisotropy, anisotropy_stderr} to an
  // existing fields file (the layout calibration/README.md documents).
  void
  append_transient(const std::string &path, const TransientData &windows);

} // namespace shearband::calibration
