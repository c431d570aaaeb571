// The DEM's scene entries: geometry/, particles/, contact/, drive/ and dem/,
// with the checks across them (the cell's radii in order, a time step the
// contact resolves, a sector the neighbour cut-off fits in, a readable initial
// file).
#pragma once

#include "common/parameter_table.h"

namespace shearband::dem
{

  void
  declare_parameters(ParameterTable &t);

} // namespace shearband::dem
