// The calibration's scene entries (calibration/): which bins it reads, and the
// flow fit's error floor and iteration limit.
#pragma once

#include "common/parameter_table.h"

namespace shearband::calibration
{

  void
  declare_parameters(ParameterTable &t);

} // namespace shearband::calibration
