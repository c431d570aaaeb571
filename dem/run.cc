#include "dem/run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <random>

#include "common/code_version.h"
#include "common/contact_law.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/json_file.h"
#include "dem/checkpoint.h"
#include "dem/preparation.h"
#include "dem/system.h"
#include "dem/vtu_output.h"

namespace shearband::dem
{

  namespace fs = std::filesystem;

  void
  validate(const Scene &scene)
  {
    // The scene's checks (dem/parameters.cc) cover each entry and the time step
    // against t_c; here only what needs the DEM's view of the geometry.
    const auto &pp = scene.particles;
    if (scene.geometry.type == GeometryType::box &&
        (scene.geometry.box_lx < 4 * pp.radius_max ||
         scene.geometry.box_ly < 4 * pp.radius_max))
      throw InputError(
        scene.file,
        "geometry/box size",
        "each side must hold at least two of the largest particles");
  }

  namespace
  {

    // One formatted line to the run's log stream (the console, or what the
    // caller chose).
    void
    say(std::ostream &log, const char *format, ...)
      __attribute__((format(printf, 2, 3)));
    void
    say(std::ostream &log, const char *format, ...)
    {
      char    line[512];
      va_list args;
      va_start(args, format);
      std::vsnprintf(line, sizeof line, format, args);
      va_end(args);
      log << line << std::flush;
    }

    class Progress
    {
    public:
      Progress(std::ostream &log, bool quiet, double interval)
        : log_(log)
        , quiet_(quiet)
        , interval_(interval)
      {}
      void
      report(const char *phase,
             System     &s,
             double      t,
             double      t_end,
             double      extra_value,
             const char *extra_name)
      {
        const auto   now   = clock::now();
        const double since = std::chrono::duration<double>(now - last_).count();
        if (quiet_ || since < interval_)
          return;
        const double rate = (s.step - last_step_) / since; // steps per second
        const double eta  = rate > 0 && t_end > t ? (t_end - t) / s.dt / rate :
                                                    0; // t_end <= 0: unknown
        char         eta_text[32] =
          "ETA unknown"; // settling ends on kinetic energy, not on a time
        if (t_end > 0)
          std::snprintf(eta_text,
                        sizeof eta_text,
                        "ETA %dm%02ds",
                        int(eta) / 60,
                        int(eta) % 60);
        say(
          log_,
          "[dem] %s t = %.4g%s%.4g s  step %lld  %.4g steps/s  %.3g particle-steps/s  %s %.3g  "
          "max overlap %.2g %%  %s\n",
          phase,
          t,
          t_end > 0 ? " / " : ", free fall ",
          t_end > 0 ? t_end : -t_end,
          s.step,
          rate,
          rate * s.particles.n_mobile,
          extra_name,
          extra_value,
          100 * s.peak_overlap,
          eta_text);
        s.peak_overlap = 0;
        last_          = now;
        last_step_     = s.step;
      }
      void
      reset(long long step)
      {
        last_step_ = step;
        last_      = clock::now();
      }

    private:
      using clock = std::chrono::steady_clock;
      std::ostream     &log_;
      bool              quiet_;
      double            interval_;
      clock::time_point last_      = clock::now();
      long long         last_step_ = 0;
    };

    long long
    steps_for(double interval, double dt)
    {
      return interval > 0 ?
               std::max(1LL, (long long)std::llround(interval / dt)) :
               0;
    }

    void
    check(const Fault &f, const std::string &checkpoint)
    {
      if (f)
        throw RunError(
          f.message + "; the last good checkpoint is " +
          (fs::exists(checkpoint) ? checkpoint : std::string("(none yet)")));
    }

  } // namespace

  RunSummary
  run(const Scene &scene, const RunOptions &options)
  {
    std::ostream &log = options.log ? *options.log : std::cerr;
    validate(scene);
    const std::string dir = options.output_directory;
    fs::create_directories(dir);
    const std::string checkpoint = dir + "/checkpoint.h5";

    System          sys(scene, Geometry::from_scene(scene));
    std::mt19937_64 rng(scene.dem.seed);
    RunClock        clock;
    RunObserver    *observer = options.observer;
    if (options.resume)
      {
        if (!fs::exists(checkpoint))
          throw InputError(checkpoint,
                           "",
                           "--resume: no checkpoint to resume from");
        read_checkpoint(checkpoint, sys, clock, rng, observer);
      }
    else
      {
        populate(sys, scene, rng);
        sys.initialise();
        if (!scene.particles.initial_file.empty() || scene.dem.gravity == 0)
          clock.phase = Phase::shearing;
        if (clock.phase == Phase::shearing)
          sys.start_shearing();
        write_checkpoint(checkpoint, sys, clock, rng, scene.text, observer);
      }
    auto &p = sys.particles;
    if (!options.quiet)
      say(
        log,
        "[dem] %zu mobile + %zu glued particles, dt = %.3g s, %s kernel, %d thread(s)\n",
        p.n_mobile,
        p.n_glued(),
        sys.dt,
        p.rotations ? "frictional" : "frictionless",
        sys.threads);

    Progress progress(log, options.quiet, scene.dem.progress_interval);
    progress.reset(sys.step);
    // The code's identity goes into every checkpoint; its digest of the
    // executable is computed once per process, here rather than inside the
    // timed steps.
    code_identity();
    const auto      wall_start = std::chrono::steady_clock::now();
    const long long step_start = sys.step;
    long long       steps_done = 0;

    if (clock.phase == Phase::settling)
      {
        sys.speed_limit = settling_speed_limit(scene);
        // Settle: at least the free-fall time of the highest particle, then
        // until E_kin per particle < fraction * m g d.
        double z_top = 0, mass = 0, diameter = 0;
        for (std::size_t i = 0; i < p.n_mobile; ++i)
          {
            z_top = std::max(z_top, p.z[i]);
            mass += 1.0 / p.inv_mass[i];
            diameter += 2 * p.radius[i];
          }
        mass /= p.n_mobile;
        diameter /= p.n_mobile;
        const double t_fall    = std::sqrt(2 * z_top / scene.dem.gravity);
        const double threshold = scene.particles.settle_energy_fraction * mass *
                                 scene.dem.gravity * diameter;
        const long long chunk = std::max(1LL, steps_for(0.01, sys.dt));
        const long long every =
          steps_for(scene.dem.checkpoint_interval, sys.dt);
        for (;;)
          {
            const double ke = sys.kinetic_energy() / p.n_mobile;
            if (sys.time() >= t_fall && ke < threshold)
              break;
            if (sys.time() > scene.particles.settle_max_time)
              {
                char why[200];
                std::snprintf(
                  why,
                  sizeof why,
                  "the packing did not settle within particles/settle max time = %g s (E_kin per particle "
                  "%.3g J, %.3g x the target %.3g J): raise particles/settle max time",
                  scene.particles.settle_max_time,
                  ke,
                  ke / threshold,
                  threshold);
                throw RunError(why);
              }
            check(sys.advance(chunk), checkpoint);
            steps_done += chunk;
            if (every > 0 && sys.step % every < chunk)
              write_checkpoint(
                checkpoint, sys, clock, rng, scene.text, observer);
            progress.report("settling",
                            sys,
                            sys.time(),
                            -t_fall,
                            ke / threshold,
                            "E_kin/target");
          }
        clock.settle_time = sys.time();
        clock.phase       = Phase::shearing;
        sys.speed_limit   = 0;
        sys.start_shearing();
        progress.reset(sys.step);
        write_checkpoint(checkpoint, sys, clock, rng, scene.text, observer);
        if (!options.quiet)
          say(log,
              "[dem] settled after %.3g s; shearing with Omega = %.4g rad/s\n",
              clock.settle_time,
              sys.geometry.omega);
      }

    // Shear. Events fall on fixed step multiples so that a resumed run meets
    // the same ones.
    const long long end_step =
      (long long)std::llround(scene.dem.end_time / sys.dt);
    const long long every_checkpoint =
      steps_for(scene.dem.checkpoint_interval, sys.dt);
    const long long every_snapshot =
      steps_for(scene.dem.snapshot_interval, sys.dt);
    const long long every_vtu    = steps_for(scene.dem.vtu_interval, sys.dt);
    const long long every_report = std::max(1LL, steps_for(0.01, sys.dt));
    const long long every_sample =
      observer ? steps_for(observer->interval(), sys.dt) : 0;
    VtuSeries vtu(dir + "/vtu");
    if (every_snapshot > 0)
      fs::create_directories(dir + "/snapshots");
    auto next_multiple = [](long long step, long long every) {
      return every > 0 ? (step / every + 1) * every :
                         std::numeric_limits<long long>::max();
    };
    while (sys.step < end_step)
      {
        const long long target =
          std::min<long long>({end_step,
                               next_multiple(sys.step, every_checkpoint),
                               next_multiple(sys.step, every_snapshot),
                               next_multiple(sys.step, every_vtu),
                               next_multiple(sys.step, every_report),
                               next_multiple(sys.step, every_sample)});
        const long long n = target - sys.step;
        check(sys.advance(n), checkpoint);
        steps_done += n;
        if (every_snapshot > 0 && sys.step % every_snapshot == 0)
          {
            char name[64];
            std::snprintf(name,
                          sizeof name,
                          "/snapshots/snapshot_%06lld.h5",
                          sys.step / every_snapshot);
            write_snapshot(dir + name, sys, scene.text);
          }
        if (every_sample > 0 && sys.step % every_sample == 0)
          observer->observe(sys, dir);
        if (every_vtu > 0 && sys.step % every_vtu == 0)
          vtu.write(sys, sys.step / every_vtu, scene.dem.vtu_interval);
        if (every_checkpoint > 0 && sys.step % every_checkpoint == 0 &&
            sys.step < end_step)
          write_checkpoint(checkpoint, sys, clock, rng, scene.text, observer);
        progress.report("shear",
                        sys,
                        sys.time(),
                        scene.dem.end_time,
                        double(sys.list.builds),
                        "list builds");
      }
    clock.phase = Phase::done;
    write_checkpoint(checkpoint, sys, clock, rng, scene.text, observer);

    RunSummary summary;
    summary.simulated_time   = sys.time();
    summary.steps            = sys.step - step_start;
    summary.mobile_particles = (long long)p.n_mobile;
    summary.glued_particles  = (long long)p.n_glued();
    summary.wall_seconds     = std::chrono::duration<double>(
                             std::chrono::steady_clock::now() - wall_start)
                             .count();
    summary.particle_steps_per_second =
      summary.wall_seconds > 0 ?
        double(steps_done) * p.n_mobile / summary.wall_seconds :
        0;
    if (!options.quiet)
      say(
        log,
        "[dem] done: t = %.4g s, %lld steps in %.3g s, %.3g particle-steps/s\n",
        summary.simulated_time,
        steps_done,
        summary.wall_seconds,
        summary.particle_steps_per_second);
    // The run's figures for the pipeline's summary.
    {
      nlohmann::json j = {
        {"simulated_time", summary.simulated_time},
        {"steps_this_run", steps_done},
        {"mobile_particles", summary.mobile_particles},
        {"glued_particles", summary.glued_particles},
        {"wall_seconds_this_run", summary.wall_seconds},
        {"particle_steps_per_second", summary.particle_steps_per_second},
        {"time_step", sys.dt},
        {"threads", sys.threads},
        {"averaging_samples", observer ? observer->samples() : std::size_t(0)},
        {"resumed", options.resume},
        {"list_builds", sys.timing.list_builds},
        {"list_build_seconds", sys.timing.list_seconds},
        {"load_balance", sys.adaptive_balance ? "adaptive" : "fixed"},
        {"code", code_identity()}};
      // Where each thread's time went (the rest of the wall: the list rebuilds,
      // the output and the averaging between calls of advance).
      using Clock = StepTiming::PerThread;
      for (auto [name, member] :
           {std::pair{"pair_force", &Clock::pair_seconds},
            std::pair{"integrate", &Clock::integrate_seconds},
            std::pair{"wait", &Clock::wait_seconds},
            std::pair{"remote", &Clock::remote_seconds}})
        {
          auto &per_thread = j[std::string(name) + "_seconds_per_thread"] =
            nlohmann::json::array();
          for (const auto &t : sys.timing.threads)
            per_thread.push_back(t.*member);
        }
      // The last row split's shares of the counted work (equal unless dem/load
      // balance = adaptive found the threads' speeds unequal), to 4 decimals.
      auto &shares = j["work_shares"] = nlohmann::json::array();
      for (const double share : sys.work_shares())
        shares.push_back(std::round(share * 1e4) / 1e4);
      write_json_file((fs::path(dir) / "dem_summary.json").string(), j);
    }
    if (observer)
      observer->finish(dir, summary, log, options.quiet);
    return summary;
  }

} // namespace shearband::dem
