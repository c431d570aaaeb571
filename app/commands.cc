// The commands' work, typed: what shearband dem, calibrate and predict do once
// their arguments are parsed (cli.cc), and what the pipeline calls for its
// stages.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <set>
#include <string>

#include "app/cli.h"
#include "app/command_checks.h"
#include "app/scene_parameters.h"
#include "averaging/online.h"
#include "calibration/calibrate.h"
#include "calibration/laws.h"
#include "common/code_version.h"
#include "common/directory_lock.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"
#include "common/json_file.h"
#include "continuum/continuum.h"
#include "dem/run.h"
#include "flowfit/flow_calibration.h"

#ifndef SHEARBAND_VERSION
#  define SHEARBAND_VERSION "unknown"
#endif

namespace shearband::cli
{

  namespace fs = std::filesystem;

  void
  require_exists(const std::string &path,
                 const std::string &what,
                 bool               directory)
  {
    std::error_code ec;
    if (!fs::exists(path, ec))
      throw InputError(path, "", what + " does not exist");
    if (directory && !fs::is_directory(path, ec))
      throw InputError(path, "", what + " must be a directory");
    if (!directory && fs::is_directory(path, ec))
      throw InputError(path, "", what + " is a directory, not a file");
  }

  // --resume continues the checkpoint's run: a scene whose physics differs
  // from the one stored in the checkpoint would continue another run under
  // its name (and the stored scene would misstate it). Only the run's length,
  // its output intervals and its performance knobs may change; anything else
  // is refused, naming the entry.
  void
  check_resume_scene(const Scene &scene, const std::string &checkpoint)
  {
    static const std::set<std::string> may_change = {"dem/end time",
                                                     "dem/checkpoint interval",
                                                     "dem/snapshot interval",
                                                     "dem/vtu interval",
                                                     "dem/threads",
                                                     "dem/load balance",
                                                     "dem/progress interval",
                                                     "dem/overlap limit",
                                                     "dem/sort interval",
                                                     "dem/skin"};
    std::string                        text;
    {
      const Hdf5File f(checkpoint, Hdf5File::Mode::read);
      if (!f.has_attribute("scene"))
        return; // a checkpoint without its scene: nothing to compare
      text = f.read_attribute_string("scene");
    }
    const Scene stored = read_scene_from_string(text, checkpoint + " (scene)");
    for (const auto &path : parameter_paths(scene_parameters()))
      {
        if (may_change.count(path) || path.rfind("calibration/", 0) == 0 ||
            path.rfind("continuum/", 0) == 0 || path.rfind("output/", 0) == 0)
          continue;
        const std::string now =
                            parameter_value(scene_parameters(), scene, path),
                          then =
                            parameter_value(scene_parameters(), stored, path);
        if (now != then)
          throw InputError(
            scene.file,
            path,
            "--resume with " + now + " where the checkpoint's run has " + then +
              ": resuming would continue another run's physics; start a new run (without "
              "--resume), or resume with the checkpoint's value");
      }
  }

  void
  run_calibrate(const CalibrateRequest &request, std::ostream &out)
  {
    const std::string              &fields_path = request.fields_path;
    const std::string              &law_path    = request.law_path;
    calibration::CalibrationOptions options;
    options.model   = request.model;
    options.program = std::string("shearband ") + SHEARBAND_VERSION +
                      " calibrate (" + code_identity() + ")";
    // The calibration/ entries (bin selection, flowing fraction) and dem/end
    // time (for the shear path; the file's averaging_end_time attribute wins
    // inside calibrate_file): from --scene, else from the scene the fields
    // were made with. --scene lets a user (and shearband run) change the
    // calibration without redoing the DEM.
    std::optional<Scene> calibration_scene;
    auto                 apply = [&](const Scene &scene) {
      calibration_scene               = scene;
      options.shearing_time           = scene.dem.end_time;
      options.selection.wall_distance = scene.calibration.wall_distance;
      options.selection.surface_distance = scene.calibration.surface_distance;
      options.selection.min_samples = scene.calibration.min_samples;
      options.flowing_fraction = scene.calibration.flowing_fraction;
    };
    if (request.scene)
      {
        apply(*request.scene);
      }
    else
      {
        std::string text;
        try
          {
            Hdf5File f(fields_path, Hdf5File::Mode::read);
            text = f.read_attribute_string("scene");
          }
        catch (const std::exception &)
          {
            // no scene in the file: the shear path is reported as unknown,
            // the selection is the default
          }
        if (!text.empty())
          {
            try
              {
                apply(read_scene_from_string(text,
                                             fields_path + " (scene)",
                                             request.sets));
              }
            catch (const InputError &)
              {
                if (!request.sets.empty())
                  throw; // the user's --set (or the scene they apply to) is
                         // wrong
                // a stored scene this version cannot read: the selection is
                // the default, the shear path unknown
              }
          }
        else if (!request.sets.empty())
          throw UsageError(
            "shearband calibrate: --set needs a scene: " + fields_path +
            " stores none, so give one with --scene SCENE.prm");
      }
    if (!request.flow)
      {
        calibration::calibrate_file(fields_path, law_path, options, out);
        return;
      }
    // On the flow: the continuum problem of the scene (its cell, mesh,
    // pressure and solver), with the DEM fields of FIELDS.h5 for
    // continuum/pressure = dem and the bulk density.
    if (!calibration_scene)
      throw UsageError(
        "shearband calibrate --flow: " + fields_path +
        " stores no readable scene, so give the calibration scene with --scene SCENE.prm");
    Scene scene = *calibration_scene;
    if (scene.continuum.pressure_file.empty())
      scene.continuum.pressure_file = fields_path;
    const continuum::ProblemData problem =
      continuum::problem_data(scene,
                              fs::path(fields_path).parent_path().string());
    flowfit::FlowFitOptions flow;
    flow.stderr_floor   = scene.calibration.flow_stderr_floor;
    flow.max_iterations = scene.calibration.flow_max_iterations;
    const calibration::CalibrationInput in =
      calibration::read_calibration_input(fields_path, options);
    const nlohmann::json document = flowfit::calibrate_flow(in.fields,
                                                            in.transient,
                                                            in.options,
                                                            problem,
                                                            flow,
                                                            options.model,
                                                            fields_path,
                                                            out);
    write_json_file(law_path, document);
    out << "shearband calibrate: wrote " << law_path << "\n";
  }

  void
  run_predict(const Scene       &scene,
              const std::string &law_file,
              const std::string &dir,
              std::ostream      &out)
  {
    require_exists(law_file, "the law file", false);
    const law::Law               law  = law::read_law_file(law_file);
    const continuum::ProblemData data = continuum::problem_data(scene, dir);
    std::error_code              ec;
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
      throw InputError(dir, "", "the output directory is a file");

    // Under mpirun only rank 0 writes, so only it holds the directory.
    const char                    *rank = std::getenv("OMPI_COMM_WORLD_RANK");
    std::unique_ptr<DirectoryLock> lock;
    if (!rank || std::string(rank) == "0")
      lock = std::make_unique<DirectoryLock>(dir);
    continuum::SolveReport rep;
    const FieldsData       f = continuum::predict(scene, law, dir, &rep);
    if (continuum::mpi_rank() != 0)
      return; // under mpirun: rank 0 reports
    char line[2000];
    std::snprintf(
      line,
      sizeof line,
      "shearband predict: %s, %s; %u cells, %u dofs (FE_Q(%d)), regularisation %.3g 1/s; %s: %d Newton, "
      "%d Picard, %d KINSOL iterations, %d continuation steps, %d sequencing levels, final |R| %.3g, "
      "last update %.3g Omega; %d MPI ranks; %.3g s\n",
      law::model_name(law).c_str(),
      data.pressure_description.c_str(),
      rep.n_cells,
      rep.n_dofs,
      data.degree,
      rep.regularisation,
      rep.path.c_str(),
      rep.newton_iterations,
      rep.picard_iterations,
      rep.kinsol_iterations,
      rep.continuation_steps,
      rep.sequencing_levels,
      rep.final_residual,
      rep.final_update,
      continuum::mpi_size(),
      rep.wall_seconds);
    out << line;
    // The band at the highest height with a fit (the surface band).
    for (std::size_t k = f.band_z.size(); k-- > 0;)
      if (std::isfinite(f.band_R_c[k]))
        {
          std::snprintf(
            line,
            sizeof line,
            "shearband predict: band at z = %.4g m: R_c = %.4g m, W = %.4g m\n",
            f.band_z[k],
            f.band_R_c[k],
            f.band_W[k]);
          out << line;
          break;
        }
    out << "shearband predict: " << (fs::path(dir) / "prediction.h5").string()
        << ", prediction.pvd\n";
  }

  dem::RunSummary
  run_dem(const Scene &scene, const DemRequest &request, std::ostream &out)
  {
    dem::validate(scene);
    dem::RunOptions options;
    options.output_directory = request.output_directory;
    options.resume           = request.resume;
    options.quiet            = request.quiet;
    options.log              = request.log ? request.log : &std::cerr;

    std::error_code ec;
    const fs::path  dir(options.output_directory);
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
      throw InputError(options.output_directory,
                       "",
                       "the output directory is a file");
    if (options.resume && !fs::exists(dir / "checkpoint.h5", ec))
      throw InputError(
        (dir / "checkpoint.h5").string(),
        "",
        "--resume needs the checkpoint of an earlier run in the output directory; "
        "there is none");
    if (options.resume)
      check_resume_scene(scene, (dir / "checkpoint.h5").string());

    // A run refused while it prepares (an initial file it cannot place, say)
    // leaves no directory behind that it created itself.
    const bool          existed = fs::exists(dir, ec);
    const DirectoryLock lock(options.output_directory);
    dem::RunSummary     s;
    try
      {
        s = averaging::run_with_averaging(scene, options);
      }
    catch (const InputError &)
      {
        if (!existed)
          {
            std::size_t entries = 0;
            for (const auto &e : fs::directory_iterator(dir, ec))
              entries += e.path().filename() != ".shearband.lock";
            if (entries == 0)
              fs::remove_all(dir, ec);
          }
        throw;
      }
    char line[400];
    std::snprintf(
      line,
      sizeof line,
      "shearband dem: %.6g s simulated in %lld steps, %lld mobile + %lld glued particles, "
      "%.3g s wall time, %.3g particle-steps/s; output in ",
      s.simulated_time,
      s.steps,
      s.mobile_particles,
      s.glued_particles,
      s.wall_seconds,
      s.particle_steps_per_second);
    out << line << options.output_directory << "\n";

    // The fields were accumulated while the DEM ran (averaging/enabled).
    if (!s.fields_file.empty())
      {
        std::snprintf(
          line,
          sizeof line,
          "shearband dem: averaged %zu samples into %s (%.2g %% of the wall time)\n",
          s.averaging_samples,
          s.fields_file.c_str(),
          s.wall_seconds > 0 ? 100 * s.averaging_seconds / s.wall_seconds :
                               0.0);
        out << line;
      }
    else if (scene.averaging.enabled)
      {
        out
          << "shearband dem: no fields.h5: no sample at or after averaging/start time = "
          << scene.averaging.start_time << " s\n";
      }
    return s;
  }


} // namespace shearband::cli
