// The command line of `shearband` (DESIGN.md §6): it parses the arguments,
// reads and checks the scene, and calls the stages.
//
// Exit statuses: 0 success; 1 a run that had to stop (RunError, I/O, ...);
// 2 bad input (InputError: one line naming the file, the entry and what is
// allowed) or a usage error; 3 a stage that is not implemented yet.
// Bad input writes nothing: everything is checked before any directory is
// created.
#include "app/cli.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "app/command_checks.h"
#include "app/pipeline.h"
#include "app/scene_parameters.h"
#include "averaging/online.h"
#include "calibration/calibrate.h"
#include "calibration/laws.h"
#include "common/code_version.h"
#include "common/contact_law.h"
#include "common/directory_lock.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"
#include "common/json_file.h"
#include "common/scene.h"
#include "continuum/continuum.h"
#include "dem/run.h"
#include "flowfit/flow_calibration.h"
#include "interop/export_lammps.h"
#include "interop/import.h"

#ifndef SHEARBAND_VERSION
#  define SHEARBAND_VERSION "unknown"
#endif
#ifndef SHEARBAND_DEAL_II_VERSION
#  define SHEARBAND_DEAL_II_VERSION "unknown"
#endif

namespace fs = std::filesystem;

namespace shearband::cli
{
  namespace
  {

    // The streams of the current run() (the program's std::cout/std::cerr, or a
    // test's string streams).
    std::ostream *out_stream = &std::cout;
    std::ostream *err_stream = &std::cerr;
    std::ostream &
    out()
    {
      return *out_stream;
    }

    const char *const usage_text =
      "Usage: shearband COMMAND [ARGS]\n"
      "\n"
      "Commands (the stages of the pipeline scene.prm -> dem -> fields.h5 -> calibrate\n"
      "-> law.json -> predict -> prediction.h5 -> compare):\n"
      "  dem SCENE.prm [-o DIR] [--set PATH=VALUE]... [--threads N] [--resume] [--quiet]\n"
      "      run the DEM: prepare (generate and settle, or read particles/initial file),\n"
      "      shear until dem/end time; checkpoints, snapshots and VTU files go to DIR\n"
      "  average INPUT... [--scene SCENE.prm] [-o DIR] [--set PATH=VALUE]...\n"
      "      micro-macro averaging of a run directory, or of LAMMPS/LIGGGHTS dumps\n"
      "      (dump custom + dump local, gzip too) or MercuryDPM .data/.fstat files\n"
      "      with the geometry of --scene -> DIR/fields.h5\n"
      "  export-lammps SCENE.prm DIR [--set PATH=VALUE]...\n"
      "      an input deck for LAMMPS (box) or LIGGGHTS (ring cells, mesh walls)\n"
      "      of the same scene, whose dumps 'shearband average' reads back\n"
      "  calibrate FIELDS.h5 [-o LAW.json] [--model NAME] [--scene SCENE.prm] [--flow] [--set PATH=VALUE]...\n"
      "      fit the constitutive laws to the fields -> law.json (the calibration/ entries\n"
      "      of SCENE.prm, else of the scene stored in FIELDS.h5); --flow fits them so that\n"
      "      the continuum solution of the scene reproduces the DEM's omega/Omega\n"
      "  predict SCENE.prm --law LAW.json [-o DIR] [--set PATH=VALUE]...\n"
      "      continuum (finite-element) prediction -> DIR/prediction.h5\n"
      "  compare DIR\n"
      "      fields.h5 vs prediction.h5 -> summary.json and the report\n"
      "  run SCENE.prm [-o DIR] [--set PATH=VALUE]... [--threads N] [--transfer A.prm,B.prm] [--force[=STAGE]]\n"
      "      all stages; a stage whose inputs and code are unchanged is not redone (a DEM run\n"
      "      from other code is reused, and said so); --force redoes every stage, --force=STAGE\n"
      "      that stage and those named STAGE_... (e.g. dem, calibrate, predict, transfer)\n"
      "  params [SCENE.prm] [--set PATH=VALUE]... [--format prm|json]\n"
      "      every parameter with its default, range and documentation (with the\n"
      "      scene's values if given, and what the engine derives from them: t_c, the\n"
      "      time step, the skin); the output is itself a scene file\n"
      "\n"
      "Options:\n"
      "  -o, --output DIR     output directory (default: output/directory of the scene,\n"
      "                       else runs/<scene name>/)\n"
      "  --set PATH=VALUE     override a parameter, '/' between subsections,\n"
      "                       e.g. --set \"dem/time step=1e-5\" (repeatable); in run,\n"
      "                       the engine's (dem/ time step, threads, load balance, skin,\n"
      "                       sort and output intervals) hold for the --transfer scenes too\n"
      "  --threads N          threads of the DEM (overrides dem/threads)\n"
      "  --resume             continue from DIR/checkpoint.h5\n"
      "  -q, --quiet          no progress lines\n"
      "  -h, --help           this text;  --version  the version\n"
      "\n"
      "Exit status: 0 success, 1 a run stopped, 2 bad input or usage, 3 not implemented.\n";

    // The parsed command line of one subcommand.
    struct Args
    {
      std::vector<std::string> positional;
      std::map<std::string, std::string>
                               values;   // canonical flag -> value (last wins)
      std::set<std::string>    switches; // canonical flags without a value
      std::vector<std::string> sets;     // --set PATH=VALUE, in order
    };

    // Parses ARGS (after the subcommand) against the flags COMMAND accepts.
    // VALUED/SWITCHES map every accepted spelling to its canonical name.
    Args
    parse(const std::string                        &command,
          const std::vector<std::string>           &args,
          const std::map<std::string, std::string> &valued,
          const std::map<std::string, std::string> &switches,
          bool                                      allow_set)
    {
      Args a;
      bool options_done = false;
      for (std::size_t i = 0; i < args.size(); ++i)
        {
          const std::string &arg = args[i];
          if (options_done || arg.empty() || arg[0] != '-' || arg == "-")
            {
              a.positional.push_back(arg);
              continue;
            }
          if (arg == "--")
            {
              options_done = true;
              continue;
            }
          std::string flag      = arg, value;
          bool        has_value = false;
          const auto  eq        = arg.find('=');
          if (arg.rfind("--", 0) == 0 && eq != std::string::npos)
            {
              flag      = arg.substr(0, eq);
              value     = arg.substr(eq + 1);
              has_value = true;
            }
          auto take_value = [&]() {
            if (has_value)
              return value;
            if (i + 1 >= args.size())
              throw UsageError("shearband " + command + ": option " + flag +
                               " needs a value");
            return args[++i];
          };
          if (allow_set && flag == "--set")
            {
              a.sets.push_back(take_value());
            }
          else if (valued.count(flag))
            {
              a.values[valued.at(flag)] = take_value();
            }
          else if (switches.count(flag) && !has_value)
            {
              a.switches.insert(switches.at(flag));
            }
          else
            {
              throw UsageError("shearband " + command + ": unknown option '" +
                               arg + "' (see shearband --help)");
            }
        }
      return a;
    }

    void
    expect_positional(const std::string &command,
                      const Args        &a,
                      std::size_t        min,
                      std::size_t        max,
                      const std::string &what)
    {
      if (a.positional.size() < min)
        throw UsageError("shearband " + command + ": missing " + what +
                         " (see shearband --help)");
      if (a.positional.size() > max)
        throw UsageError("shearband " + command + ": unexpected argument '" +
                         a.positional[max] + "' (see shearband --help)");
    }

    bool
    wants_help(const std::vector<std::string> &args)
    {
      for (const auto &a : args)
        {
          if (a == "--")
            return false;
          if (a == "-h" || a == "--help")
            return true;
        }
      return false;
    }

    std::string
    default_output(const Scene &scene)
    {
      if (!scene.output_directory.empty())
        return scene.output_directory;
      return (fs::path("runs") / scene.name).string() + "/";
    }


    const std::map<std::string, std::string> output_flag = {{"-o", "output"},
                                                            {"--output",
                                                             "output"}};

    // `shearband COMMAND --help`: that command's lines of the usage text, and
    // the options.
    std::string
    command_usage(const std::string &command)
    {
      std::istringstream in(usage_text);
      std::string line, text = "Usage: shearband " + command + " ...\n\n",
                        options;
      bool in_command = false, in_options = false;
      while (std::getline(in, line))
        {
          if (line.rfind("Options:", 0) == 0)
            in_options = true;
          if (in_options)
            {
              options += line + "\n";
              continue;
            }
          if (line.rfind("  ", 0) == 0 &&
              line.rfind("      ", 0) != 0) // a command's first line
            in_command = line.rfind("  " + command + " ", 0) == 0 ||
                         line == "  " + command;
          if (in_command)
            text += line + "\n";
        }
      return text + "\n" + options;
    }

    // --threads N of dem and run: checked before anything is written.
    std::string
    checked_threads(const std::string &t)
    {
      char      *end = nullptr;
      const long n   = std::strtol(t.c_str(), &end, 10);
      if (t.empty() || *end != '\0' || n < 1 || n > 4096)
        throw InputError(
          "--threads",
          "dem/threads",
          "'" + t +
            "' is not allowed: expected an integer n with 1 <= n <= 4096");
      return t;
    }

    int
    cmd_dem(const std::vector<std::string> &args)
    {
      auto valued         = output_flag;
      valued["--threads"] = "threads";
      const Args a =
        parse("dem",
              args,
              valued,
              {{"--resume", "resume"}, {"-q", "quiet"}, {"--quiet", "quiet"}},
              true);
      expect_positional(
        "dem", a, 1, 1, "the scene file (shearband dem SCENE.prm)");

      std::vector<std::string> overrides = a.sets;
      if (a.values.count("threads"))
        overrides.push_back("dem/threads=" +
                            checked_threads(a.values.at("threads")));

      // Everything is checked before anything is written.
      const Scene scene = read_scene(a.positional[0], overrides);
      DemRequest  request;
      request.output_directory = a.values.count("output") ?
                                   a.values.at("output") :
                                   default_output(scene);
      request.resume           = a.switches.count("resume") > 0;
      request.quiet            = a.switches.count("quiet") > 0;
      run_dem(scene, request, out());
      return 0;
    }


    int
    cmd_average(const std::vector<std::string> &args)
    {
      auto valued       = output_flag;
      valued["--scene"] = "scene";
      const Args a      = parse("average", args, valued, {}, true);
      expect_positional(
        "average",
        a,
        1,
        static_cast<std::size_t>(-1),
        "the input (a run directory, LAMMPS dumps or MercuryDPM files)");
      // A run directory of shearband dem, or files of other engines (interop/:
      // LAMMPS or LIGGGHTS dumps, MercuryDPM .data/.fstat), which need --scene
      // for the geometry.
      std::vector<interop::InputKind> kinds;
      for (const auto &input : a.positional)
        kinds.push_back(interop::classify_input(input));
      const bool directory = kinds.front() == interop::InputKind::run_directory;
      if (directory && a.positional.size() != 1)
        throw UsageError("shearband average: one run directory at a time");
      if (!directory && !a.values.count("scene"))
        throw UsageError(
          "shearband average: LAMMPS/LIGGGHTS and MercuryDPM files need --scene SCENE.prm "
          "(the geometry and the averaging grid)");
      const std::string dir =
        directory ? a.positional[0] :
                    fs::path(a.positional[0]).parent_path().string();
      // The scene: --scene, or the one the snapshots were written with.
      const Scene scene =
        a.values.count("scene") ?
          read_scene(a.values.at("scene"), a.sets) :
          read_scene_from_string(averaging::snapshot_scene_text(dir),
                                 dir + "/snapshots (scene)",
                                 a.sets);
      const FieldsData    fields  = directory ?
                                      averaging::average_snapshots(scene, dir) :
                                      interop::average_files(scene, a.positional);
      const std::string   out_dir = a.values.count("output") ?
                                      a.values.at("output") :
                                      (dir.empty() ? "." : dir);
      const DirectoryLock lock(out_dir);
      const std::string   path = (fs::path(out_dir) / "fields.h5").string();
      write_fields(path, fields);
      out() << "shearband average: " << fields.numbers.at("samples")
            << " snapshots, " << fields.n_r() << " x " << fields.n_z()
            << " bins; " << path << "\n";
      return 0;
    }

    int
    cmd_export_lammps(const std::vector<std::string> &args)
    {
      const Args a = parse("export-lammps", args, {}, {}, true);
      expect_positional(
        "export-lammps",
        a,
        2,
        2,
        "the scene file and the output directory (shearband export-lammps SCENE.prm DIR)");
      // Everything is checked before anything is written.
      const Scene scene = read_scene(a.positional[0], a.sets);
      dem::validate(scene);
      std::error_code ec;
      if (fs::exists(a.positional[1], ec) &&
          !fs::is_directory(a.positional[1], ec))
        throw InputError(a.positional[1], "", "the output directory is a file");
      const interop::ExportResult r =
        interop::export_lammps(scene, a.positional[1]);
      std::string files;
      for (const auto &f : r.files)
        files += " " + f;
      char line[300];
      std::snprintf(
        line,
        sizeof line,
        "shearband export-lammps: %s deck for %lld particles, dt = %.4g s, %lld steps, dumps every %lld steps:",
        r.engine.c_str(),
        r.particles,
        r.time_step,
        r.steps,
        r.dump_every);
      out() << line << files << " in " << a.positional[1]
            << "\nshearband export-lammps: run with: " << r.run_command << "\n";
      return 0;
    }

    int
    cmd_calibrate(const std::vector<std::string> &args)
    {
      auto valued       = output_flag;
      valued["--model"] = "model";
      valued["--scene"] = "scene";
      const Args a =
        parse("calibrate", args, valued, {{"--flow", "flow"}}, true);
      expect_positional("calibrate",
                        a,
                        1,
                        1,
                        "the fields file (shearband calibrate DIR/fields.h5)");
      require_exists(a.positional[0], "the fields file", false);
      if (a.values.count("model"))
        {
          law::check_family(a.values.at("model"), "--model", "");
        }
      CalibrateRequest request;
      request.fields_path = a.positional[0];
      request.law_path =
        a.values.count("output") ?
          a.values.at("output") :
          (fs::path(request.fields_path).parent_path() / "law.json").string();
      if (a.values.count("model"))
        request.model = a.values.at("model");
      request.flow = a.switches.count("flow") > 0;
      if (a.values.count("scene"))
        request.scene = read_scene(a.values.at("scene"), a.sets);
      request.sets = a.sets;
      run_calibrate(request, out());
      return 0;
    }

    int
    cmd_predict(const std::vector<std::string> &args)
    {
      auto valued     = output_flag;
      valued["--law"] = "law";
      const Args a    = parse("predict", args, valued, {}, true);
      expect_positional(
        "predict",
        a,
        1,
        1,
        "the scene file (shearband predict SCENE.prm --law LAW.json)");
      if (!a.values.count("law"))
        throw UsageError(
          "shearband predict: --law LAW.json is required (see shearband --help)");
      // Everything is checked before anything is written.
      const Scene scene = read_scene(a.positional[0], a.sets);
      run_predict(scene,
                  a.values.at("law"),
                  a.values.count("output") ? a.values.at("output") :
                                             default_output(scene),
                  out());
      return 0;
    }

    int
    cmd_compare(const std::vector<std::string> &args)
    {
      const Args a = parse("compare", args, {}, {}, false);
      expect_positional(
        "compare", a, 1, 1, "the run directory (shearband compare DIR)");
      require_exists(a.positional[0], "the run directory", true);
      const DirectoryLock lock(a.positional[0]);
      pipeline::compare(a.positional[0], scene_parameters(), out());
      pipeline::report(a.positional[0], out());
      return 0;
    }

    int
    cmd_run(const std::vector<std::string> &raw)
    {
      auto valued          = output_flag;
      valued["--threads"]  = "threads";
      valued["--transfer"] = "transfer";
      std::vector<std::string> args, force;
      for (const auto &arg : raw)
        {
          if (arg == "--force")
            force.push_back("all");
          else if (arg.rfind("--force=", 0) == 0 && arg.size() > 8)
            force.push_back(arg.substr(8));
          else
            args.push_back(arg);
        }
      const Args a = parse("run", args, valued, {}, true);
      expect_positional(
        "run", a, 1, 1, "the scene file (shearband run SCENE.prm)");
      pipeline::RunRequest request;
      request.scene_file = a.positional[0];
      request.sets       = a.sets;
      if (a.values.count("output"))
        request.output_directory = a.values.at("output");
      if (a.values.count("threads"))
        request.threads = checked_threads(a.values.at("threads"));
      request.force = force;
      if (a.values.count("transfer"))
        { // comma-separated scene files
          std::stringstream list(a.values.at("transfer"));
          for (std::string item; std::getline(list, item, ',');)
            if (!item.empty())
              {
                require_exists(item, "the transfer scene", false);
                request.transfer_scenes.push_back(item);
              }
        }
      return pipeline::run(request, out(), *err_stream);
    }

    // What the engine derives from a scene (the closed forms of
    // common/contact_law.h), as comments, so that the output stays a scene
    // file and scripts need no copy of the formulas.
    void
    print_derived(const Scene &s, std::ostream &o)
    {
      const double t_c = scene_contact_duration(s.contact.normal_stiffness,
                                                s.contact.normal_damping,
                                                s.particles.mean_radius,
                                                s.particles.density);
      const double dt  = scene_time_step(s);
      char         text[400];
      std::snprintf(
        text,
        sizeof text,
        "# Derived from the scene (not parameters):\n"
        "#   contact duration t_c = %.10g s (two spheres of the mean radius)\n"
        "#   time step = %.10g s (t_c / %.6g)\n"
        "#   skin = %.10g m\n",
        t_c,
        dt,
        t_c / dt,
        scene_skin(s));
      o << text;
    }

    int
    cmd_params(const std::vector<std::string> &args)
    {
      const Args a = parse("params", args, {{"--format", "format"}}, {}, true);
      expect_positional("params", a, 0, 1, "");
      const std::string format =
        a.values.count("format") ? a.values.at("format") : "prm";
      if (format != "prm" && format != "json")
        throw UsageError("shearband params: --format " + format +
                         " is not allowed; allowed: prm, json");
      if (a.positional.empty() && !a.sets.empty())
        throw UsageError("shearband params: --set needs a scene file");
      std::optional<Scene> scene;
      if (!a.positional.empty())
        scene = read_scene(a.positional[0], a.sets);
      if (format == "prm")
        {
          print_parameters(scene_parameters(),
                           out(),
                           scene ? &*scene : nullptr);
          if (scene)
            print_derived(*scene, out());
          return 0;
        }
      // JSON: every parameter with its documentation, the values allowed, the
      // default and the value (the scene's, if given), for scripts and GUIs.
      nlohmann::ordered_json doc =
        nlohmann::ordered_json::object(); // in declaration order
      for (const auto &p : parameter_info(scene_parameters()))
        doc[p.path] = {{"doc", p.doc},
                       {"allowed", p.allowed},
                       {"default", p.default_value},
                       {"value",
                        scene ?
                          parameter_value(scene_parameters(), *scene, p.path) :
                          p.default_value}};
      out() << doc.dump(2) << "\n";
      return 0;
    }

    int
    dispatch(const std::vector<std::string> &args)
    {
      if (args.empty() || args[0] == "-h" || args[0] == "--help" ||
          args[0] == "help")
        {
          out() << usage_text;
          return 0;
        }
      if (args[0] == "--version" || args[0] == "version")
        {
          out() << "shearband " << SHEARBAND_VERSION << " (deal.II "
                << SHEARBAND_DEAL_II_VERSION << "; git " << code_git()
                << ", binary " << code_digest() << ")\n";
          return 0;
        }
      static const std::map<std::string,
                            int (*)(const std::vector<std::string> &)>
        commands = {
          {"dem", cmd_dem},
          {"average", cmd_average},
          {"calibrate", cmd_calibrate},
          {"predict", cmd_predict},
          {"compare", cmd_compare},
          {"run", cmd_run},
          {"params", cmd_params},
          {"export-lammps", cmd_export_lammps},
        };
      const auto it = commands.find(args[0]);
      if (it == commands.end())
        throw UsageError("shearband: unknown command '" + args[0] +
                         "' (see shearband --help)");
      const std::vector<std::string> rest(args.begin() + 1, args.end());
      if (wants_help(rest))
        {
          out() << command_usage(args[0]);
          return 0;
        }
      return it->second(rest);
    }

    // Messages are printed as one line.
    std::string
    one_line(std::string s)
    {
      while (!s.empty() && (s.back() == '\n' || s.back() == '\r'))
        s.pop_back();
      for (char &c : s)
        if (c == '\n' || c == '\r')
          c = ' ';
      return s;
    }

    // "shearband: " unless the message already names the program.
    std::string
    prefixed(const std::string &what)
    {
      return what.rfind("shearband", 0) == 0 ? one_line(what) :
                                               "shearband: " + one_line(what);
    }

  } // namespace

  int
  guarded(std::ostream &err, const std::function<int()> &body)
  {
    try
      {
        return body();
      }
    catch (const InputError &e)
      {
        err << "shearband: " << one_line(e.what()) << std::endl;
        return 2;
      }
    catch (const UsageError &e)
      {
        err << prefixed(e.what()) << std::endl;
        return 2;
      }
    catch (const NotImplemented &e)
      {
        err << prefixed(e.what()) << std::endl;
        return 3;
      }
    catch (const RunError &e)
      {
        err << prefixed(e.what()) << std::endl;
        return 1;
      }
    catch (const std::exception &e)
      {
        err << "shearband: error: " << one_line(e.what()) << std::endl;
        return 1;
      }
  }

  int
  run(const std::vector<std::string> &args,
      std::ostream                   &out,
      std::ostream                   &err)
  {
    // Restore the caller's streams on the way out: the tests call run()
    // in-process, one command after another.
    struct Streams
    {
      std::ostream *out, *err;
      ~Streams()
      {
        out_stream = out;
        err_stream = err;
      }
    } saved{out_stream, err_stream};
    out_stream = &out;
    err_stream = &err;
    return guarded(err, [&] {
      const int status = dispatch(args);
      out.flush();
      return status;
    });
  }

} // namespace shearband::cli
