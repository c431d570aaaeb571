// Band metrics of compare: the prediction's band against the DEM's over the validation
// heights, and whether the DEM band itself is steady over its averaging interval.
#pragma once

#include <nlohmann/json.hpp>

#include "common/fields_file.h"

namespace shearband::pipeline {

// R_c rms [d] and W rms [%] of the prediction p against the DEM over 0.2 H <= z <= H - 2 d,
// beside the DEM's median standard errors.
nlohmann::json validation_json(const FieldsData& dem, const FieldsData& p);

// The drift of the DEM band between the halves of the averaging interval against its
// standard error (from /windows), and the band's history from the shear start.
nlohmann::json steadiness_json(const FieldsData& dem);

}  // namespace shearband::pipeline
