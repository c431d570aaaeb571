// The shear-band fit of DESIGN.md §3: at one height, omega/Omega against r is
// fitted by 1/2 + 1/2 erf((r - R_c) / W) (Fenistein & van Hecke). One fitter
// for the DEM fields and the continuum predictions, so both are measured the
// same way.
#pragma once

#include <string>
#include <vector>

namespace shearband
{

  struct BandFit
  {
    bool        ok = false;
    std::string why;            // when !ok: the reason no band was fitted
    double      R_c = 0, W = 0; // centre and width [m]
    double      R_c_stderr = 0,
           W_stderr        = 0; // 1-sigma, from the covariance at the optimum
    double rms_residual = 0; // sqrt(mean of squared residuals) of omega/Omega
    int    iterations   = 0;
    int    n_points     = 0;
  };

  // Weighted least squares (Levenberg–Marquardt, analytic Jacobian) on the
  // points with finite values. sigma: per-point standard errors (empty = all
  // equal). With sigma given the covariance is (J^T S^-2 J)^-1; without, it is
  // scaled by the residual variance. Converged when the relative step is below
  // 1e-10.
  BandFit
  fit_band(const std::vector<double> &r,
           const std::vector<double> &omega_ratio,
           const std::vector<double> &sigma = {});

} // namespace shearband
