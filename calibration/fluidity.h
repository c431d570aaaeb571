// The fluidity field of the DEM bins for the nonlocal fluidity model (Henann &
// Kamrin 2013, DESIGN.md §4): g = gamma_dot / mu per selected bin, and its
// Laplacian on the (r, z) bin grid by finite differences,
//   rz: lap g = (1/r) d/dr (r dg/dr) + d2g/dz2,   xz: lap g = d2g/dx2 +
//   d2g/dz2,
// the radial term in conservative form with r at the faces (r_{i+-1/2} = the
// mean of the two centres), three-point differences on the (possibly
// non-uniform) grid. A bin enters (a "stencil bin") only when it and its four
// neighbours are all selected, flow (gamma_dot above the rest rate) and have mu
// > 0: no one-sided differences at the edges of the selection.
#pragma once

#include <string>

#include "calibration/fit_models.h"
#include "calibration/selection.h"
#include "common/fields_file.h"

namespace shearband::calibration
{

  struct FluidityStencil
  {
    FluidityData             data;
    std::vector<std::size_t> iz, ir; // the stencil bins' grid indices
    std::size_t              candidates =
      0; // selected bins with a fluidity (gamma_dot > rest, mu > 0)
  };

  FluidityStencil
  fluidity_stencil(const FieldsData &fields,
                   const Selection  &selection,
                   double            rest_strain_rate);

} // namespace shearband::calibration
