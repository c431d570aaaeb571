#include "app/pipeline.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "app/cli.h"
#include "app/scene_parameters.h"
#include "app/stage_book.h"
#include "calibration/laws.h"
#include "common/atomic_file.h"
#include "common/code_version.h"
#include "common/directory_lock.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/json_file.h"
#include "common/scene.h"
#include "common/xdmf.h"
#include "compare/band_validation.h"
#include "compare/stage_values.h"
#include "flowfit/flow_calibration.h"

#ifndef SHEARBAND_VERSION
#  define SHEARBAND_VERSION "unknown"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

namespace shearband::pipeline
{

  namespace
  {

    // A transfer scene as it runs: its file with the run's engine settings;
    // a ring cell with averaged fields.
    Scene
    read_transfer_scene(const std::string &file, const RunRequest &req)
    {
      const Scene other = read_scene(file, engine_settings(req.sets));
      if (other.geometry.type == GeometryType::box || !other.averaging.enabled)
        throw InputError(
          file,
          "geometry/type",
          "a transfer scene must be a ring cell with averaging/enabled");
      return other;
    }

    // One `shearband run` after its checks: the stages in order, each a
    // method; run() reads like the pipeline. What one stage leaves for the
    // next (the fields, the calibrated families, the transfer and size
    // directories) is a member.
    class Pipeline
    {
    public:
      Pipeline(const RunRequest &req,
               const Scene      &scene,
               std::string       dir,
               std::ostream     &out,
               std::ostream     &err)
        : req(req)
        , scene(scene)
        , dir(std::move(dir))
        , out(out)
        , err(err)
        , book(this->dir)
        , stages(book, out)
        , code(code_digest())
        , scene_model(model_values(scene_parameters(), scene))
      {
        book.force(req.force);
      }

      // The stages in order, each a step that runs one or more StageSpecs
      // through `stages`; a step's non-zero status stops the run with it.
      int
      run()
      {
        using Step                = int (Pipeline::*)();
        static const Step steps[] = {&Pipeline::dem,
                                     &Pipeline::calibrate,
                                     &Pipeline::predict,
                                     &Pipeline::transfers,
                                     &Pipeline::convergence_study,
                                     &Pipeline::size_study,
                                     &Pipeline::compare_and_report};
        for (const Step step : steps)
          if (const int status = (this->*step)())
            return status;
        return 0;
      }

    private:
      const RunRequest &req;
      const Scene      &scene;
      const std::string dir;
      std::ostream     &out, &err;
      StageBook         book;
      StageRunner       stages;
      // scene_model: what the stages that read the whole scene depend on
      const std::string code, scene_model;
      std::string       fields, fields_hash, calibration_values, flow_values;
      std::vector<std::string> flow, calibrated;
      std::string              best_law, convergence, summary;
      std::vector<std::string> transfer_dirs, size_dirs;

      void
      note(const std::string &stage, const std::string &what) const
      {
        stages.note(stage, what);
      }

      // --- DEM, with the fields accumulated online (a stage, in DEM_DIR; 0 on
      // success): the scene file with the entries SETS ("path=value"), read
      // as SC.
      int
      dem_stage(const std::string              &stage,
                const std::string              &scene_file,
                const Scene                    &sc,
                const std::vector<std::string> &sets,
                const std::string              &dem_dir)
      {
        const std::string f    = (fs::path(dem_dir) / "fields.h5").string();
        const std::string hash = dem_hash(sc);
        // A DEM recorded by a code that hashed the engine-only entries too is
        // the same DEM.
        book.rehash(stage, dem_hash(sc, true), hash);
        const StageSpec spec{
          stage,
          hash,
          {f, (fs::path(dem_dir) / "dem_summary.json").string()},
          ""};
        if (stages.up_to_date(spec))
          {
            // The policy: a DEM run (minutes to hours) is reused across code
            // versions, loudly; every other stage is redone when the code
            // changes (its hash holds the code's digest).
            const std::string made_by = book.entry(stage).value(
              "code", std::string("an unrecorded code version"));
            if (made_by != code_identity())
              note(stage,
                   "REUSING a DEM run made by " + made_by + " (this is " +
                     code_identity() + "); --force=" + stage + " redoes it");
            else
              note(stage, "up to date");
            return 0;
          }
        const bool resume = book.started_with(stage, hash) &&
                            fs::exists(fs::path(dem_dir) / "checkpoint.h5");
        if (!resume)
          book.start(stage, hash);
        return stages.execute(spec, [&]() -> StageOutcome {
          // The stage's scene: its file with the run's --set entries (the
          // size study's sector among them) and --threads.
          std::vector<std::string> overrides = sets;
          if (!req.threads.empty())
            overrides.push_back("dem/threads=" + req.threads);
          note(stage, resume ? "resuming from the checkpoint" : "running");
          const StageResult r = call_stage(out, [&](std::ostream &o) {
            cli::DemRequest request;
            request.output_directory = dem_dir;
            request.resume           = resume;
            // The DEM's progress lines, live on the console and in run.log.
            request.log = &err;
            cli::run_dem(read_scene(scene_file, overrides), request, o);
          });
          if (r.status != 0)
            {
              err << r.err;
              return {"failed", last_line(r.err), r.status};
            }
          if (!fs::exists(f))
            {
              err
                << "shearband run: the DEM run of " << scene_file
                << " wrote no fields.h5 (is averaging/start time before dem/end time?)\n";
              return {"failed", "no fields.h5", 1};
            }
          return {"done", last_line(r.out)};
        });
      }

      // --- Predictions (a stage: the scene file with the entries SETS, law ->
      // PDIR/prediction.h5; a failure is recorded).
      void
      predict_stage(const std::string              &stage,
                    const std::string              &scene_file,
                    const Scene                    &sc,
                    const std::string              &text,
                    const std::vector<std::string> &sets,
                    const std::string              &law,
                    const std::string              &pdir,
                    const std::string              &fields_file)
      {
        const std::string prediction =
          (fs::path(pdir) / "prediction.h5").string();
        const std::string hash = Hash().add(code).add(text).add_file(law).hex();
        stages.run({stage, hash, {}, prediction}, [&]() -> StageOutcome {
          std::vector<std::string> overrides = sets;
          // continuum/pressure = dem (and the bulk density) read this run's
          // fields unless the scene names a file.
          if (sc.continuum.pressure_file.empty())
            overrides.push_back("continuum/pressure file=" + fields_file);
          const StageResult r = call_stage(out, [&](std::ostream &o) {
            cli::run_predict(read_scene(scene_file, overrides), law, pdir, o);
          });
          if (r.status == 0)
            return {"done", last_line(r.out)};
          // A law the solver cannot solve is reported, and the others go on.
          note(stage, "failed: " + last_line(r.err));
          fs::remove(prediction);
          return {"failed", last_line(r.err)};
        });
      }

      // A width set by the mesh is no prediction: each prediction is repeated
      // on the mesh refined once less (PDIR/coarser/), and compare marks a band
      // that moves between the two.
      void
      predict_and_check(const std::string       &stage,
                        const std::string       &scene_file,
                        const Scene             &sc,
                        const std::string       &text,
                        std::vector<std::string> sets,
                        const std::string       &law,
                        const std::string       &pdir,
                        const std::string       &fields_file)
      {
        predict_stage(
          stage, scene_file, sc, text, sets, law, pdir, fields_file);
        const std::string coarser = (fs::path(pdir) / "coarser").string();
        if (sc.continuum.refinements < 1 ||
            !fs::exists(fs::path(pdir) / "prediction.h5"))
          {
            fs::remove_all(coarser);
            return;
          }
        sets.push_back("continuum/refinements=" +
                       std::to_string(sc.continuum.refinements - 1));
        predict_stage("mesh_check_" + stage,
                      scene_file,
                      sc,
                      text,
                      sets,
                      law,
                      coarser,
                      fields_file);
      }

      // The DEM of the run's scene, with its online averaging: DIR/fields.h5.
      int
      dem()
      {
        fields = (fs::path(dir) / "fields.h5").string();
        if (const int status =
              dem_stage("dem", req.scene_file, scene, req.sets, dir))
          return status;
        // The calibration reads its entries from this scene (not from the one
        // stored in fields.h5), so that a change of calibration/ redoes the
        // calibration and not the DEM.
        calibration_values =
          scene_values(scene_parameters(), scene, {"calibration/"});
        fields_hash = Hash().add_fields(fields).hex();

        return 0;
      }

      // Every law family (laws/MODEL.json), then the run's law (law.json).
      int
      calibrate()
      {
        // --- Calibration: every family, and the best (law.json).
        fs::create_directories(fs::path(dir) / "laws");
        // The flow families are fitted on the flow (calibrate --flow: the
        // continuum in the loop), so their calibration also depends on the
        // cell, the drive and the solver's entries.
        flow        = law::flow_family_names();
        flow_values = scene_values(
          scene_parameters(),
          scene,
          {"continuum/", "geometry/", "drive/", "particles/", "dem/gravity"});
        for (const auto &model : law::family_names())
          {
            const std::string law =
              (fs::path(dir) / "laws" / (model + ".json")).string();
            const bool on_flow =
              std::find(flow.begin(), flow.end(), model) != flow.end();
            const std::string stage = "calibrate_" + model,
                              hash  = Hash()
                                       .add(code)
                                       .add(fields_hash)
                                       .add(model)
                                       .add(calibration_values)
                                       .add(on_flow ? "flow\n" + flow_values :
                                                      "stress")
                                       .hex();
            if (const int status =
                  stages.run({stage, hash, {}, law}, [&]() -> StageOutcome {
                    fs::remove(law);
                    const cli::CalibrateRequest request{
                      fields, law, model, on_flow, scene, req.sets};
                    const StageResult r = call_stage(out, [&](std::ostream &o) {
                      cli::run_calibrate(request, o);
                    });
                    // A family the data cannot identify is a result, not a
                    // failure of the run.
                    if (r.status == 2)
                      {
                        note(stage, "not identifiable: " + last_line(r.err));
                        return {"not identifiable", last_line(r.err)};
                      }
                    if (r.status != 0)
                      {
                        err << r.err;
                        return {"failed", last_line(r.err), r.status};
                      }
                    return {"done", last_line(r.out)};
                  }))
              return status;
            if (fs::exists(law))
              calibrated.push_back(model);
          }
        // law.json: the flow family with the lowest flow AIC (all fitted to the
        // same bins with the same weights), chosen on this scene alone: the
        // transfer scenes are only predicted. With no flow family fitted, the
        // stress calibration's best by held-out error.
        best_law = (fs::path(dir) / "law.json").string();
        {
          Hash h;
          h.add(code).add(fields_hash).add(calibration_values).add("best");
          for (const auto &model : flow)
            {
              const std::string law =
                (fs::path(dir) / "laws" / (model + ".json")).string();
              if (fs::exists(law))
                h.add_file(law);
            }
          const std::string hash = h.hex();
          stages.run({"calibrate", hash, {}, best_law}, [&]() -> StageOutcome {
            fs::remove(best_law);
            std::string best;
            double      best_aic = INFINITY;
            json        choice   = json::array();
            for (const auto &model : flow)
              {
                const std::string law =
                  (fs::path(dir) / "laws" / (model + ".json")).string();
                if (!fs::exists(law))
                  continue;
                const json   j   = read_json_file(law);
                const double aic = j["fit"].value("aic", double(INFINITY));
                choice.push_back(
                  {{"model", model},
                   {"flow_aic", aic},
                   {"flow_rmse", j["fit"].value("rmse", double(NAN))}});
                if (aic < best_aic)
                  best_aic = aic, best = model;
              }
            if (!best.empty())
              {
                json doc = read_json_file(
                  (fs::path(dir) / "laws" / (best + ".json")).string());
                doc["fit"]["selected_by"] =
                  "lowest flow aic among the flow families (shearband run, calibration scene only)";
                doc["fit"]["flow_choice"] = choice;
                write_json_file(best_law, doc);
                note("calibrate", best + " (lowest flow aic)");
                return {"done", best + " by the lowest flow aic"};
              }
            const StageResult r = call_stage(out, [&](std::ostream &o) {
              cli::run_calibrate({fields, best_law, "", false, scene, req.sets},
                                 o);
            });
            return {r.status == 0 ? "done" : "not identifiable",
                    last_line(r.status == 0 ? r.out : r.err)};
          });
        }
        if (calibrated.empty())
          {
            err << "shearband run: no law family could be calibrated on "
                << fields << " (see " << dir
                << "/stages.json); nothing to predict\n";
            return 2;
          }

        return 0;
      }

      // Every calibrated law on this scene: predictions/MODEL.
      int
      predict()
      {
        // A family not calibrated in this run (no longer identifiable on new
        // fields) keeps no prediction from an earlier run: compare would report
        // it against these fields.
        for (const auto &model : law::family_names())
          if (std::find(calibrated.begin(), calibrated.end(), model) ==
              calibrated.end())
            fs::remove_all(fs::path(dir) / "predictions" / model);
        for (const auto &model : calibrated)
          predict_and_check(
            "predict_" + model,
            req.scene_file,
            scene,
            scene_model,
            req.sets,
            (fs::path(dir) / "laws" / (model + ".json")).string(),
            (fs::path(dir) / "predictions" / model).string(),
            fields);
        return 0;
      }

      int
      transfers()
      {
        // --- Calibrate here, predict there: each transfer scene's DEM and the
        // predictions with this scene's laws, compared in
        // DIR/transfer/NAME/summary.json.
        // A family runs with one engine setting (engine_settings).
        const std::vector<std::string> numerics = engine_settings(req.sets);
        for (const auto &transfer_file : req.transfer_scenes)
          {
            const Scene       other = read_transfer_scene(transfer_file, req);
            const std::string tdir =
              (fs::path(dir) / "transfer" / other.name).string();
            fs::create_directories(tdir);
            const std::string text = model_values(scene_parameters(), other);
            if (const int status = dem_stage("transfer_dem_" + other.name,
                                             transfer_file,
                                             other,
                                             numerics,
                                             tdir))
              return status;
            for (const auto &model : law::family_names())
              if (std::find(calibrated.begin(), calibrated.end(), model) ==
                  calibrated.end())
                fs::remove_all(fs::path(tdir) / "predictions" / model);
            for (const auto &model : calibrated)
              predict_and_check(
                "transfer_predict_" + other.name + "_" + model,
                transfer_file,
                other,
                text,
                numerics,
                (fs::path(dir) / "laws" / (model + ".json")).string(),
                (fs::path(tdir) / "predictions" / model).string(),
                (fs::path(tdir) / "fields.h5").string());
            std::ostringstream quiet;
            compare(tdir, scene_parameters(), quiet); // cheap: always redone
            transfer_dirs.push_back(tdir);
          }

        return 0;
      }

      int
      convergence_study()
      {
        // --- Continuum cost against discretisation error: the best model (or
        // the first that was predicted) on meshes of 1..continuum/convergence
        // refinements, Q1 and Q2.
        std::string convergence_model;
        if (fs::exists(best_law))
          {
            const json        l = read_json_file(best_law);
            const std::string m = l.value("model", "");
            if (fs::exists(fs::path(dir) / "predictions" / m / "prediction.h5"))
              convergence_model = m;
          }
        for (const auto &m : calibrated)
          if (convergence_model.empty() &&
              fs::exists(fs::path(dir) / "predictions" / m / "prediction.h5"))
            convergence_model = m;
        convergence = (fs::path(dir) / "convergence.json").string();
        if (!convergence_model.empty() &&
            scene.continuum.convergence_refinements > 0)
          {
            const std::string law =
              (fs::path(dir) / "laws" / (convergence_model + ".json")).string();
            const std::string hash =
              Hash().add(code).add(scene_model).add_file(law).hex();
            stages.run(
              {"convergence", hash, {convergence}, ""}, [&]() -> StageOutcome {
                json rows = json::array();
                for (int degree = 1; degree <= 2; ++degree)
                  for (int refinements = 1;
                       refinements <= scene.continuum.convergence_refinements;
                       ++refinements)
                    {
                      const std::string cdir =
                        (fs::path(dir) / "convergence" /
                         ("q" + std::to_string(degree) + "_r" +
                          std::to_string(refinements)))
                          .string();
                      std::vector<std::string> overrides = req.sets;
                      if (scene.continuum.pressure_file.empty())
                        overrides.push_back("continuum/pressure file=" +
                                            fields);
                      overrides.push_back("continuum/degree=" +
                                          std::to_string(degree));
                      overrides.push_back("continuum/refinements=" +
                                          std::to_string(refinements));
                      std::ostringstream quiet;
                      const StageResult  r =
                        call_stage(quiet, [&](std::ostream &o) {
                          cli::run_predict(read_scene(req.scene_file,
                                                      overrides),
                                           law,
                                           cdir,
                                           o);
                        });
                      json row = {{"degree", degree},
                                  {"refinements", refinements},
                                  {"status", r.status}};
                      if (r.status == 0)
                        {
                          const FieldsData p = read_fields(
                            (fs::path(cdir) / "prediction.h5").string());
                          row["n_dofs"] = p.numbers.count("n_dofs") ?
                                            p.numbers.at("n_dofs") :
                                            0.0;
                          row["solve_seconds"] =
                            p.numbers.count("solve_seconds") ?
                              p.numbers.at("solve_seconds") :
                              0.0;
                          row["wall_seconds"] = r.seconds;
                          row["band"]         = band_json(p);
                          row["file"] =
                            (fs::path(cdir) / "prediction.h5").string();
                        }
                      else
                        {
                          row["message"] = last_line(r.err);
                        }
                      rows.push_back(row);
                      if (r.seconds > 5)
                        break; // the next mesh would cost 4-8 times more than
                               // this one
                    }
                write_json_file(convergence,
                                {{"model", convergence_model}, {"rows", rows}});
                return {"done", convergence_model};
              });
          }
        return 0;
      }

      int
      size_study()
      {
        // --- DEM size study: the same physics at other sector angles (more or
        // fewer particles), for the report's DEM cost against the statistical
        // error of the band.
        for (const double angle : size_study_angles(scene))
          {
            Scene other                 = scene;
            other.geometry.sector_angle = angle;
            char name[64];
            std::snprintf(name, sizeof name, "sector_%g", angle);
            const std::string sdir = (fs::path(dir) / "size" / name).string();
            fs::create_directories(sdir);
            std::vector<std::string> sets = req.sets;
            sets.push_back("geometry/sector angle=" +
                           parameter_value(scene_parameters(),
                                           other,
                                           "geometry/sector angle"));
            // A size-study run that fails (e.g. its overlap guard) costs the
            // report one curve, not the run: it is recorded in stages.json and
            // the run goes on.
            if (const int status = dem_stage("size_dem_" + std::string(name),
                                             req.scene_file,
                                             other,
                                             sets,
                                             sdir))
              {
                note("size_dem_" + std::string(name),
                     "failed (exit " + std::to_string(status) +
                       "): left out of the report");
                continue;
              }
            size_dirs.push_back(sdir);
          }
        return 0;
      }

      int
      compare_and_report()
      {
        // --- Compare and report.
        Hash inputs;
        inputs.add(code).add(fields_hash);
        for (const auto &d : size_dirs)
          inputs.add_fields((fs::path(d) / "fields.h5").string()).add(d);
        if (fs::exists(convergence))
          inputs.add_file(convergence);
        for (const auto &t : transfer_dirs)
          inputs.add_fields((fs::path(t) / "fields.h5").string()).add(t);
        if (fs::exists(best_law))
          inputs.add_file(best_law);
        for (const auto &model : law::family_names())
          { // what compare() reads: every prediction present
            const auto prediction =
              fs::path(dir) / "predictions" / model / "prediction.h5";
            if (fs::exists(prediction))
              inputs.add(model).add_fields(prediction.string());
          }
        summary = (fs::path(dir) / "summary.json").string();
        {
          stages.run({"compare", inputs.hex(), {summary}, ""}, [&] {
            compare(dir, scene_parameters(), out);
            return StageOutcome{};
          });
        }
        {
          const std::string index =
            (fs::path(dir) / "report" / "index.html").string();
          const std::string hash =
            Hash().add_file(summary).add(report_scripts()).hex();
          stages.run({"report", hash, {index}, ""}, [&] {
            report(dir, out);
            return StageOutcome{};
          });
        }
        out << "[run] done: " << summary << ", "
            << (fs::path(dir) / "report" / "index.html").string() << "\n";
        return 0;
      }
    };

  } // namespace

  std::string
  dem_hash(const Scene &scene, bool legacy)
  {
    return Hash()
      .add(SHEARBAND_VERSION)
      .add(legacy ? legacy_dem_values(scene_parameters(), scene) :
                    dem_values(scene_parameters(), scene))
      .hex();
  }

  std::vector<std::string>
  engine_settings(const std::vector<std::string> &sets)
  {
    // How a scene runs: the engine-only entries, and the time step and the
    // outputs, which a family shares although they change what it produces.
    std::vector<std::string> shared = engine_only_entries();
    for (const char *path :
         {"dem/time step", "dem/snapshot interval", "dem/vtu interval"})
      shared.push_back(path);
    const auto squeezed = [](const std::string &path) {
      std::string s;
      for (const char c : path)
        if (!std::isspace(static_cast<unsigned char>(c)))
          s += c;
      return s;
    };
    std::vector<std::string> out;
    for (const auto &entry : sets)
      {
        const std::string path = squeezed(entry.substr(0, entry.find('=')));
        for (const auto &name : shared)
          if (path == squeezed(name))
            out.push_back(entry);
      }
    return out;
  }

  int
  run(const RunRequest &req, std::ostream &console, std::ostream &console_err)
  {
    const Scene       scene = read_scene(req.scene_file, req.sets);
    const std::string dir   = req.output_directory.empty() ?
                                (fs::path("runs") / scene.name).string() :
                                req.output_directory;
    if (scene.geometry.type == GeometryType::box)
      throw InputError(
        req.scene_file,
        "geometry/type",
        "shearband run needs a ring cell (split_bottom or couette); "
        "the box has no continuum prediction");
    if (!scene.averaging.enabled)
      throw InputError(
        req.scene_file,
        "averaging/enabled",
        "shearband run needs the averaged fields: set it to true");
    for (const double angle : size_study_angles(scene))
      { // each angle must make a valid scene, before anything runs
        std::vector<std::string> sets = req.sets;
        char                     set[80];
        std::snprintf(set, sizeof set, "geometry/sector angle=%.17g", angle);
        sets.push_back(set);
        read_scene(req.scene_file, sets);
      }
    for (const auto &file : req.transfer_scenes) // before hours of DEM
      read_transfer_scene(file, req);
    const DirectoryLock lock(dir); // the stages, called in-process, share it
    // What the console shows also goes to DIR/run.log, each line with its time;
    // the scene as run (with the --set values) to DIR/scene.prm.
    std::ofstream log_file(fs::path(dir) / "run.log", std::ios::app);
    log_file << "\n[" << now_utc() << "] " << code_identity()
             << ": shearband run " << req.scene_file << "\n";
    TimedTee out_buffer(console.rdbuf(), log_file.rdbuf()),
      err_buffer(console_err.rdbuf(), log_file.rdbuf());
    std::ostream out(&out_buffer), err(&err_buffer);
    write_file_atomic((fs::path(dir) / "scene.prm").string(),
                      scene_to_prm(scene_parameters(), scene));
    return Pipeline(req, scene, dir, out, err).run();
  }

} // namespace shearband::pipeline
