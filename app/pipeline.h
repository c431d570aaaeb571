// The whole pipeline (issue #6): scene -> dem (+ online fields) -> calibrate
// (every law family) -> predict (every calibrated law) -> compare
// (summary.json) -> report (report/index.html). Each stage records a hash of
// its inputs in DIR/stages.json; a stage whose inputs are unchanged and whose
// outputs exist is not redone, and an interrupted DEM stage resumes from its
// checkpoint.
//
// Layout of DIR (the DEM's own output directory):
//   checkpoint.h5, fields.h5, snapshots/, vtu/, dem_summary.json    the DEM
//   stage laws/MODEL.json, law.json (the best by held-out error) calibration
//   predictions/MODEL/prediction.h5 (+ VTU)                         continuum
//   transfer/NAME/{fields.h5,predictions/MODEL,summary.json}       --transfer
//   scenes summary.json, report/index.html compare, report stages.json what was
//   done, with what
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "compare/compare.h"

namespace shearband::pipeline
{

  struct RunRequest
  {
    std::string              scene_file;
    std::vector<std::string> sets;             // --set PATH=VALUE
    std::string              output_directory; // empty: runs/<scene name>
    std::string              threads;          // empty: the scene's
    // Calibrate here, predict there: scenes (other fill heights, rotation
    // rates) whose DEM runs in DIR/transfer/NAME/ and is predicted with this
    // scene's laws.
    std::vector<std::string> transfer_scenes;
    // --force (all stages) or --force=STAGE (that stage and those named
    // STAGE_...): redone even when up to date.
    std::vector<std::string> force;
  };

  // The --set entries of a run that its transfer scenes take too: the
  // engine's numerics and outputs (dem/ time step, threads, load balance,
  // skin, sort interval, and the progress, checkpoint, snapshot and VTU
  // intervals), which say how a scene is run. What a scene is (every other
  // entry, dem/ end time, gravity, seed and overlap limit among them) stays
  // the transfer file's own.
  std::vector<std::string>
  engine_settings(const std::vector<std::string> &sets);

  // The DEM stage's input hash for SCENE (the project version and
  // dem_values); LEGACY: with legacy_dem_values, the hash older codes
  // recorded, so that their DEM runs are recognised.
  std::string
  dem_hash(const Scene &scene, bool legacy = false);

  // Runs every stage that is not up to date; returns the exit status.
  int
  run(const RunRequest &request, std::ostream &out, std::ostream &err);

} // namespace shearband::pipeline
