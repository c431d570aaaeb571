#include "calibration/parameters.h"

namespace shearband::calibration
{

  void
  declare_parameters(ParameterTable &t)
  {
    t.add(real(
      "calibration/wall distance",
      SCENE_FIELD(calibration.wall_distance),
      non_negative(),
      "Bins closer than this to the inner or outer wall are left out of the "
      "calibration [mean particle diameters]"));
    t.add(real(
      "calibration/surface distance",
      SCENE_FIELD(calibration.surface_distance),
      non_negative(),
      "Bins closer than this below the fill height are left out of the calibration "
      "[mean particle diameters]"));
    t.add(real(
      "calibration/min samples",
      SCENE_FIELD(calibration.min_samples),
      non_negative(),
      "Bins with fewer particle-samples are left out of the calibration [-]"));
    t.add(real(
      "calibration/flowing fraction",
      SCENE_FIELD(calibration.flowing_fraction),
      open_closed(0, 1),
      "The rate-independent law mu = mu_max(p) is fitted to the flowing bins only (its "
      "yield value): those whose strain rate exceeds this fraction of the band's, the "
      "95th percentile of the selected bins' strain rates [-]"));
    t.add(real(
      "calibration/flow stderr floor",
      SCENE_FIELD(calibration.flow_stderr_floor),
      open_closed(0, 1),
      "Calibration on the flow (shearband calibrate --flow): the standard error of "
      "omega/Omega in a bin is raised to at least this value, so that bins at rest or "
      "turning rigidly (block errors near 0) do not outweigh the band [-]"));
    t.add(integer(
      "calibration/flow max iterations",
      SCENE_FIELD(calibration.flow_max_iterations),
      1,
      1000,
      "Calibration on the flow: Levenberg-Marquardt iterations per law family (each "
      "one or more finite-element solves) before the fit is reported as failed [-]"));
  }

} // namespace shearband::calibration
