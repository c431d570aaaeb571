// Entry point of the DEM stage: prepare (generate+settle or read a LAMMPS dump,
// or resume from a checkpoint), then shear until dem/end time, writing
// checkpoints, snapshots and VTU files into the output directory.
#pragma once

#include <ostream>
#include <string>

#include "common/scene.h"
#include "dem/run_observer.h"

namespace shearband::dem
{

  struct RunOptions
  {
    std::string output_directory; // required
    bool        resume = false; // continue from output_directory/checkpoint.h5
    bool        quiet  = false; // no progress lines
    std::ostream *log =
      nullptr; // where the progress lines go; nullptr = std::cerr
    // takes the system while it shears (the online averaging); may be null
    RunObserver *observer = nullptr;
  };

  struct RunSummary
  {
    double    simulated_time            = 0;
    long long steps                     = 0;
    long long mobile_particles          = 0;
    long long glued_particles           = 0;
    double    wall_seconds              = 0;
    double    particle_steps_per_second = 0;
    // Online averaging (averaging/enabled): the samples taken, the wall time
    // they cost, and the fields file written at the end ("" when there was no
    // sample).
    std::size_t averaging_samples = 0;
    double      averaging_seconds = 0;
    std::string fields_file;
  };

  // Checks what only the DEM can check (time step against t_c, geometry that
  // cannot hold the particles, ...); throws InputError naming the entry.
  void
  validate(const Scene &scene);

  // With an observer, it is called every observer->interval() of shear, its
  // state is kept in the checkpoints, and it finishes after the last step
  // (averaging::run_with_averaging wires the online averaging).
  RunSummary
  run(const Scene &scene, const RunOptions &options);

} // namespace shearband::dem
