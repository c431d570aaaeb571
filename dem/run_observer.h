// What watches a DEM run while it shears: the online averaging
// (averaging/online.h) is one. The DEM knows only this interface, so the
// averaging stage sits above the engine and is fed by it.
#pragma once

#include <cstddef>
#include <ostream>
#include <string>

namespace shearband
{
  class Hdf5File;
}

namespace shearband::dem
{

  class System;
  struct RunSummary;

  class RunObserver
  {
  public:
    virtual ~RunObserver() = default;
    // Seconds of shear between observations (<= 0: none).
    virtual double
    interval() const = 0;
    // At every multiple of interval() while the run shears; `run_directory`
    // names the source in error messages.
    virtual void
    observe(const System &system, const std::string &run_directory) = 0;
    // The observations taken so far (dem_summary.json: averaging_samples).
    virtual std::size_t
    samples() const = 0;
    // Its state in the checkpoint, written and read with the particles, so
    // that the two always belong to the same step and --resume loses nothing.
    virtual void
    save(Hdf5File &checkpoint) const = 0;
    virtual void
    load(const Hdf5File &checkpoint) = 0;
    // After the last step: its output into the run directory, its figures into
    // the summary.
    virtual void
    finish(const std::string &run_directory,
           RunSummary        &summary,
           std::ostream      &log,
           bool               quiet) = 0;
  };

} // namespace shearband::dem
