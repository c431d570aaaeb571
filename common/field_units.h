// The SI unit of every dataset shearband writes into fields.h5 and
// prediction.h5 (the `units` attribute of each dataset; "1" for a dimensionless
// quantity).
#pragma once

#include <string>

namespace shearband
{

  // The unit of /fields/NAME (or /windows/NAME): NAME_stderr has NAME's unit.
  // Throws RunError for a name without a declared unit, so that a new field
  // declares its unit.
  std::string
  field_units(const std::string &name);

  // The unit of /band/NAME (z, R_c, W, their _stderr, residual).
  std::string
  band_units(const std::string &name);

} // namespace shearband
