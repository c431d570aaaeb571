// Band metrics of compare: the prediction's band against the DEM's over the validation
// heights, and whether the DEM band itself is steady over its averaging interval.
#pragma once

#include <nlohmann/json.hpp>

#include "common/fields_file.h"

namespace shearband::pipeline {

// R_c rms [d] and W rms [%] of the prediction p against the DEM over 0.2 H <= z <= H - 2 d,
// beside the DEM's median standard errors.
nlohmann::json validation_json(const FieldsData& dem, const FieldsData& p);

// A width set by the mesh is no prediction: the band of `fine` against that of the same law
// on the mesh refined once less (`coarse`), rms over the validation heights. W changing by
// more than 10 % is marked W_mesh_converged = false: not an error figure.
nlohmann::json mesh_check_json(const FieldsData& dem, const FieldsData& fine, const FieldsData& coarse);

// Adds to a validation block (validation_json, mesh_check_json) whether it meets the
// validation targets: R_c rms <= 0.5 d and W rms <= 10 % with a W converged in the mesh,
// and by how much it misses them.
void targets_verdict(nlohmann::json& validation);

// The drift of the DEM band between the halves of the averaging interval against its
// standard error (from /windows), and the band's history from the shear start.
nlohmann::json steadiness_json(const FieldsData& dem);

}  // namespace shearband::pipeline
