// HDF5 checkpoints (the whole state: particles, springs, neighbour list,
// forces, clock, RNG) and snapshots (what the averaging stage reads). Both are
// written to PATH.tmp and renamed, so a crash never leaves a broken file
// behind.
#pragma once

#include <random>
#include <string>

#include "common/frame.h"
#include "dem/run_observer.h"
#include "dem/system.h"

namespace shearband::dem
{

  enum class Phase : std::int64_t
  {
    settling = 0,
    shearing = 1,
    done     = 2
  };

  struct RunClock
  {
    Phase  phase       = Phase::settling;
    double settle_time = 0; // simulated time spent settling
  };

  // observer: its state (the fields accumulated so far while the DEM runs) in
  // the same file, so the particles and the averages always belong to the same
  // step.
  void
  write_checkpoint(const std::string     &path,
                   const System          &system,
                   const RunClock        &clock,
                   const std::mt19937_64 &rng,
                   const std::string     &scene_text,
                   const RunObserver     *observer = nullptr);
  // Restores into a System constructed from the same scene; throws InputError
  // when the file does not belong to this scene (particle count, time step,
  // friction). With `observer`, restores its state too.
  void
  read_checkpoint(const std::string &path,
                  System            &system,
                  RunClock          &clock,
                  std::mt19937_64   &rng,
                  RunObserver       *observer = nullptr);

  // The system's current configuration as the averaging takes it (real
  // particles, every contact with its force and branch vector).
  Frame
  capture_frame(const System &system);

  // Positions, velocities, radii, ids, motion kinds and every contact with its
  // force and branch vector, at the system's current time.
  void
  write_snapshot(const std::string &path,
                 const System      &system,
                 const std::string &scene_text);

} // namespace shearband::dem
