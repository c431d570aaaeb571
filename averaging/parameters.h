// The averaging's scene entries (averaging/) and their check against the DEM's
// run time.
#pragma once

#include "common/parameter_table.h"

namespace shearband::averaging
{

  void
  declare_parameters(ParameterTable &t);

} // namespace shearband::averaging
