// The continuum solver's scene entries (continuum/): discretisation, pressure
// model, nonlinear solver and its fallbacks.
#pragma once

#include "common/parameter_table.h"

namespace shearband::continuum
{

  void
  declare_parameters(ParameterTable &t);

} // namespace shearband::continuum
