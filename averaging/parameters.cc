#include "averaging/parameters.h"

namespace shearband::averaging
{
  namespace
  {

    void
    declare_entries(ParameterTable &t)
    {
      t.add(boolean(
        "averaging/enabled",
        SCENE_FIELD(averaging.enabled),
        "Whether the DEM run computes the averaged continuum fields [-]"));
      t.add(real(
        "averaging/start time",
        SCENE_FIELD(averaging.start_time),
        non_negative(),
        "Simulated time from which snapshots are averaged (until dem/end time) [s]"));
      t.add(selection<AveragingKernel>(
        "averaging/kernel",
        SCENE_FIELD(averaging.kernel),
        {{"bins", AveragingKernel::bins},
         {"gaussian", AveragingKernel::gaussian}},
        "Averaging kernel: bins (toroidal bins of averaging/dr x averaging/dz) or gaussian "
        "(coarse-graining kernel of averaging/width on a grid of that spacing) [-]"));
      t.add(real("averaging/dr",
                 SCENE_FIELD(averaging.dr),
                 positive(),
                 "Radial bin size or grid spacing (x for the box) [m]"));
      t.add(real("averaging/dz",
                 SCENE_FIELD(averaging.dz),
                 positive(),
                 "Vertical bin size or grid spacing [m]"));
      t.add(real(
        "averaging/width",
        SCENE_FIELD(averaging.width),
        positive(),
        "Width w of the Gaussian kernel (results should plateau for d/4 <= w <= "
        "d) [m]"));
      t.add(real(
        "averaging/sample interval",
        SCENE_FIELD(averaging.sample_interval),
        positive(),
        "Simulated time between the samples that shearband dem adds to the fields while "
        "it runs (from averaging/start time on; no snapshots needed) [s]"));
      t.add(real(
        "averaging/block interval",
        SCENE_FIELD(averaging.block_interval),
        non_negative(),
        "Samples within this much simulated time form one block; standard errors are "
        "the spread of the block means, so make it longer than the correlation time "
        "(0 = every sample its own block) [s]"));
      t.add(real(
        "averaging/window interval",
        SCENE_FIELD(averaging.window_interval),
        non_negative(),
        "When > 0, shearband dem also writes the fields of successive time windows of "
        "this length from the start of the shear (the start-up transient that "
        "calibrates the evolution law) to /windows in fields.h5; 0 = none [s]"));
    }

    // A run that would average nothing is refused before it runs, not found
    // out after it.
    void
    check_start_time(const Scene &s, const CheckFailure &fail)
    {
      if (s.averaging.enabled && !(s.averaging.start_time < s.dem.end_time))
        fail(
          "averaging/start time",
          exact_text(s.averaging.start_time) +
            " s is not allowed: it must be before dem/end time = " +
            exact_text(s.dem.end_time) +
            " s, or the run averages nothing (set averaging/enabled = false for a run without fields)");
    }

  } // namespace

  void
  declare_parameters(ParameterTable &t)
  {
    declare_entries(t);
    t.add_check(check_start_time);
  }

} // namespace shearband::averaging
