// What the pipeline's stages hash and stamp: the scene entries a stage reads,
// as "path = value" lines, and the time of day. Shared by the run and compare.
#pragma once

#include <string>
#include <vector>

#include "common/parameter_table.h"
#include "common/scene.h"

namespace shearband::pipeline
{

  // "path = value" lines of the scene's entries under PREFIXES (or, with
  // EXCLUDE, of all the others): what one stage depends on, for its hash.
  std::string
  scene_values(const ParameterTable           &table,
               const Scene                    &scene,
               const std::vector<std::string> &prefixes,
               bool                            exclude = false);

  // The entries that say only how the engine runs (paths as declared).
  const std::vector<std::string> &
  engine_only_entries();

  // Every entry of the scene but those that say only how the engine runs
  // (dem/ threads, load balance, skin, sort interval, progress and checkpoint
  // intervals): what a stage that reads the whole scene depends on.
  std::string
  model_values(const ParameterTable &table, const Scene &scene);

  // The DEM (and its online averaging) does not read the calibration,
  // continuum or output entries, nor the engine-only ones: changing those
  // must not redo a DEM run.
  std::string
  dem_values(const ParameterTable &table, const Scene &scene);

  // dem_values with the engine-only entries, as older codes hashed a DEM: so
  // that a run recognises their DEM runs.
  std::string
  legacy_dem_values(const ParameterTable &table, const Scene &scene);

  // The current time in UTC, as YYYY-MM-DDTHH:MM:SSZ.
  std::string
  now_utc();

} // namespace shearband::pipeline
