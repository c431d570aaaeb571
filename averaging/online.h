// The averaging of a DEM run while it runs: the fields from averaging/start
// time on and, with averaging/window interval > 0, one block per window from
// the shear start (the steadiness check). Fed by the DEM as its run observer;
// its sums travel in the DEM's checkpoint.
#pragma once

#include <memory>

#include "averaging/averaging.h"
#include "dem/run.h"

namespace shearband::averaging
{

  class OnlineAveraging : public dem::RunObserver
  {
  public:
    // Keeps a reference to `scene`, which must outlive it.
    explicit OnlineAveraging(const Scene &scene);

    double
    interval() const override;
    void
    observe(const dem::System &system,
            const std::string &run_directory) override;
    std::size_t
    samples() const override;
    void
    save(Hdf5File &checkpoint) const override;
    void
    load(const Hdf5File &checkpoint) override;
    // DIR/fields.h5, when there was a sample.
    void
    finish(const std::string &run_directory,
           dem::RunSummary   &summary,
           std::ostream      &log,
           bool               quiet) override;

  private:
    double   sample_interval_;
    double   start_time_;
    Averager fields_;
    // The Averager keeps a reference to its scene: the windows' lives here.
    Scene                     window_scene_;
    std::unique_ptr<Averager> windows_;
    double                    seconds_ = 0; // wall time of the observations
  };

  // dem::run with the scene's online averaging (averaging/enabled), as
  // `shearband dem` runs it.
  dem::RunSummary
  run_with_averaging(const Scene &scene, dem::RunOptions options);

} // namespace shearband::averaging
