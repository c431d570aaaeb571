#include "averaging/online.h"

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "common/hdf5_file.h"
#include "dem/checkpoint.h"

namespace shearband::averaging
{

  namespace
  {

    // The windows: blocks of averaging/window interval from the shear start.
    Scene
    window_scene(const Scene &scene)
    {
      Scene s                    = scene;
      s.averaging.start_time     = 0;
      s.averaging.block_interval = scene.averaging.window_interval;
      return s;
    }

  } // namespace

  OnlineAveraging::OnlineAveraging(const Scene &scene)
    : sample_interval_(scene.averaging.sample_interval)
    , start_time_(scene.averaging.start_time)
    , fields_(scene)
    , window_scene_(window_scene(scene))
  {
    if (scene.averaging.window_interval > 0)
      windows_ = std::make_unique<Averager>(window_scene_);
  }

  double
  OnlineAveraging::interval() const
  {
    return sample_interval_;
  }

  void
  OnlineAveraging::observe(const dem::System &system,
                           const std::string &run_directory)
  {
    const bool for_fields = system.time() >= start_time_ - 0.5 * system.dt;
    if (!for_fields && !windows_)
      return;
    const auto              t0    = std::chrono::steady_clock::now();
    const Frame             frame = dem::capture_frame(system);
    std::vector<Averager *> to;
    if (for_fields)
      to.push_back(&fields_);
    if (windows_)
      to.push_back(windows_.get());
    add_frame(to, frame, run_directory);
    seconds_ +=
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
        .count();
  }

  std::size_t
  OnlineAveraging::samples() const
  {
    return fields_.samples();
  }

  void
  OnlineAveraging::save(Hdf5File &checkpoint) const
  {
    fields_.save(checkpoint, "/averaging");
    if (windows_)
      windows_->save(checkpoint, "/averaging_windows");
  }

  void
  OnlineAveraging::load(const Hdf5File &checkpoint)
  {
    if (checkpoint.exists("/averaging/meta"))
      fields_.load(checkpoint, "/averaging");
    if (windows_ && checkpoint.exists("/averaging_windows/meta"))
      windows_->load(checkpoint, "/averaging_windows");
  }

  void
  OnlineAveraging::finish(const std::string &run_directory,
                          dem::RunSummary   &summary,
                          std::ostream      &log,
                          bool               quiet)
  {
    if (fields_.samples() == 0)
      return;
    summary.averaging_samples = fields_.samples();
    summary.averaging_seconds = seconds_;
    summary.fields_file =
      (std::filesystem::path(run_directory) / "fields.h5").string();
    FieldsData fields = fields_.finish();
    if (windows_)
      windows_->add_windows(fields);
    write_fields(summary.fields_file, fields);
    if (quiet)
      return;
    char line[512];
    std::snprintf(
      line,
      sizeof line,
      "[dem] averaged %zu samples in %zu blocks (%.3g s of wall time, %.2g %% of the run) -> %s\n",
      fields_.samples(),
      fields_.blocks(),
      seconds_,
      summary.wall_seconds > 0 ? 100 * seconds_ / summary.wall_seconds : 0.0,
      summary.fields_file.c_str());
    log << line << std::flush;
  }

  dem::RunSummary
  run_with_averaging(const Scene &scene, dem::RunOptions options)
  {
    std::unique_ptr<OnlineAveraging> averaging;
    if (scene.averaging.enabled)
      {
        averaging        = std::make_unique<OnlineAveraging>(scene);
        options.observer = averaging.get();
      }
    return dem::run(scene, options);
  }

} // namespace shearband::averaging
