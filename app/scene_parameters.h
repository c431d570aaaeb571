// The program's scene: every module's entries and checks, in the order of the
// pipeline (dem, averaging, calibration, continuum, output). This is the table
// the commands read scene files with; the stages below the app are handed it.
#pragma once

#include <string>
#include <vector>

#include "common/parameters.h"

namespace shearband
{

  const ParameterTable &
  scene_parameters();

  // read_scene and read_scene_from_string (common/parameters.h) with the
  // program's table.
  Scene
  read_scene(const std::string              &file,
             const std::vector<std::string> &overrides = {});
  Scene
  read_scene_from_string(const std::string              &text,
                         const std::string              &file,
                         const std::vector<std::string> &overrides = {});

  // The angles of output/size study sectors ("30, 45" -> {30, 45}); a malformed
  // list gives NaN entries (the scene check refuses them).
  std::vector<double>
  size_study_angles(const Scene &scene);

} // namespace shearband
