// Band metrics of compare: the prediction's band against the DEM's over the
// validation heights, and whether the DEM band itself is steady over its
// averaging interval.
#pragma once

#include <nlohmann/json.hpp>

#include "common/fields_file.h"

namespace shearband::pipeline
{

  // The band fit of a fields file as JSON arrays (null where no band was
  // fitted).
  nlohmann::json
  band_json(const FieldsData &f);

  // R_c rms [d] and W rms [%] of the prediction p against the DEM over 0.2 H <=
  // z <= H - 2 d, beside the DEM's median standard errors.
  nlohmann::json
  validation_json(const FieldsData &dem, const FieldsData &p);

  // A width set by the mesh is no prediction: the band of `fine` against that
  // of the same law on the mesh refined once less (`coarse`), rms over the
  // validation heights. W changing by more than 10 % is marked W_mesh_converged
  // = false: not an error figure.
  nlohmann::json
  mesh_check_json(const FieldsData &dem,
                  const FieldsData &fine,
                  const FieldsData &coarse);

  // Adds to a validation block (validation_json, mesh_check_json) whether it
  // meets the validation targets: R_c rms <= 0.5 d and W rms <= 10 % with a W
  // converged in the mesh, and by how much it misses them.
  void
  targets_verdict(nlohmann::json &validation);

  // The height the DEM's packing fills, from its density, against the scene's
  // fill height H: the continuum solves a cell of height H, so a packing that
  // fills another height (a particle number made for another volume fraction)
  // turns a prediction into one for another cell. `matches`: within half a
  // diameter, the validation target on R_c (near the surface, dR_c/dH of
  // Fenistein's law is -1 at H/R_s = 0.55).
  nlohmann::json
  fill_height_json(const FieldsData &dem);

  // The drift of the DEM band between the halves of the averaging interval
  // against its standard error (from /windows, in blocks of BLOCK_INTERVAL, the
  // scene's averaging/block interval), and the band's history from the shear
  // start.
  nlohmann::json
  steadiness_json(const FieldsData &dem, double block_interval);

  // The DEM's cost against the statistical error of its band, at the highest
  // height at least 2 d below the surface: the windows after the averaging
  // start are split into groups of m consecutive windows, and the scatter
  // (sample standard deviation) of the band fitted to each group is the error
  // of an averaging time of m windows; its wall time follows from the run's
  // particle-steps per second (`run`: the run's dem_summary.json). Rows for
  // every m giving a new number of groups, at least 2 of them fitted.
  nlohmann::json
  cost_curve_json(const FieldsData     &dem,
                  const std::string    &label,
                  const nlohmann::json &run);

} // namespace shearband::pipeline
