// shearband run on the CI scene: every stage's output exists and parses,
// summary.json holds the key figures, a rerun redoes nothing, a run killed in
// the middle and rerun ends with the same summary, and the report renders in
// Chromium. The first case runs the pipeline once; ctest runs it as the fixture
// of the others (tests/CMakeLists.txt), which read its directory.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

#include "app/cli.h"
#include "app/pipeline.h"
#include "app/scene_parameters.h"
#include "calibration/laws.h"
#include "common/fields_file.h"
#include "common/json_file.h"
#include "dem_fixtures.h"
#include "flowfit/flow_calibration.h"

using namespace shearband;
namespace fs = std::filesystem;
using nlohmann::json;

namespace
{

  json
  load(const fs::path &p)
  {
    std::ifstream f(p);
    REQUIRE(f.good());
    return json::parse(f);
  }

  // The summary without what legitimately differs between two runs of the same
  // inputs: wall times, dates, file paths and the "resumed" flag.
  json
  comparable(json s)
  {
    s.erase("stages");
    s.erase("source");
    s["scene"].erase("name");  // the directory's name
    s.erase("transfer");       // the killed run has no transfer scene
    s.erase("dem_size_study"); // nor a size study
    if (s.contains("dem") && s["dem"].contains("run"))
      s["dem"].erase("run");
    if (s.contains("dem"))
      s["dem"].erase("cost_curves"); // wall times, and the size study's curve
    for (auto &[name, m] : s["models"].items())
      {
        m.erase("file");
        if (m.contains("solver"))
          m["solver"].erase("solve_seconds");
        if (m.contains("fit"))
          m["fit"].erase("seconds"); // the flow fit's wall time
      }
    if (s.contains("continuum_convergence"))
      for (auto &row : s["continuum_convergence"]["rows"])
        {
          row.erase("solve_seconds");
          row.erase("wall_seconds");
          row.erase("file");
        }
    return s;
  }

  int
  run_shearband(const std::vector<std::string> &args,
                std::string                    *out = nullptr)
  {
    std::ostringstream o, e;
    const int          status = cli::run(args, o, e);
    if (out)
      *out = o.str();
    if (status != 0)
      WARN("shearband exited with " << status << ":\n" << e.str());
    return status;
  }

  const std::string size_study = "output/size study sectors=20";
  // A dem/ entry, which the transfer scenes take too (at one thread the
  // balance changes nothing in the physics).
  const std::string engine_setting = "dem/load balance=adaptive";

  std::string
  ci_scene()
  {
    return std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_ci.prm";
  }

  // The fixture's run directory, the transfer scene it used, and the summary
  // and stages as its first run left them (later cases rerun in the directory).
  fs::path
  run_dir()
  {
    return test::scratch_root() / "shearband_test_pipeline";
  }
  fs::path
  transfer_scene()
  {
    return test::scratch_root() / "shearband_test_pipeline_scene" /
           "ci_f04.prm";
  }
  fs::path
  first_run()
  {
    return test::scratch_root() / "shearband_test_pipeline_first";
  }

  // The run directory of the fixture, which the case needs.
  fs::path
  fixture_run_dir()
  {
    INFO("no fixture run in "
         << run_dir()
         << ": ctest runs \"pipeline: shearband run on the CI "
            "scene\" first (ctest -R pipeline)");
    REQUIRE(fs::exists(first_run() / "summary.json"));
    return run_dir();
  }

  std::vector<std::string>
  run_args(const fs::path &dir, const std::vector<std::string> &extra = {})
  {
    std::vector<std::string> args = {"run",
                                     ci_scene(),
                                     "-o",
                                     dir.string(),
                                     "--threads",
                                     "1",
                                     "--transfer",
                                     transfer_scene().string(),
                                     "--set",
                                     size_study,
                                     "--set",
                                     engine_setting};
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  }

} // namespace

TEST_CASE("pipeline: shearband run on the CI scene", "[.][pipeline_run]")
{
  const fs::path dir = test::temp_dir("pipeline");
  fs::remove_all(first_run());
  // A transfer scene: the CI scene at twice the rotation rate (the later entry
  // wins).
  fs::create_directories(transfer_scene().parent_path());
  {
    std::ifstream in(ci_scene());
    std::ofstream o(transfer_scene());
    o << in.rdbuf() << "\nsubsection drive\n  set rotation rate = 0.04\nend\n";
  }
  // With a DEM size study at 20 degrees (4/3 of the particles) for the report's
  // cost figure.
  std::string text;
  REQUIRE(run_shearband(run_args(dir), &text) == 0);
  // The run's log (the console's lines with their times) and the scene as run.
  {
    std::ifstream     f(dir / "run.log");
    std::stringstream t;
    t << f.rdbuf();
    CHECK(std::regex_search(
      t.str(), std::regex("\\n[0-9]{2}:[0-9]{2}:[0-9]{2} \\[run\\] done: ")));
    CHECK(t.str().find("binary ") != std::string::npos);
    // The DEM's own lines too (it writes to the run's stream, not straight to
    // stderr).
    CHECK(std::regex_search(
      t.str(),
      std::regex("\\n[0-9]{2}:[0-9]{2}:[0-9]{2} \\[dem\\] done: t = ")));
    const Scene as_run = read_scene((dir / "scene.prm").string());
    CHECK(scene_to_prm(scene_parameters(), as_run) ==
          scene_to_prm(scene_parameters(),
                       read_scene(ci_scene(), {size_study, engine_setting})));
  }
  // What the later cases compare against.
  fs::create_directories(first_run());
  fs::copy_file(dir / "summary.json", first_run() / "summary.json");
  fs::copy_file(dir / "stages.json", first_run() / "stages.json");
}

TEST_CASE("pipeline: every stage's output exists and parses",
          "[.][pipeline_outputs]")
{
  const fs::path dir = fixture_run_dir();
  // The bundled scene writes a few particle frames for ParaView, with the
  // walls.
  CHECK(fs::exists(dir / "vtu" / "particles.pvd"));
  CHECK(fs::exists(dir / "vtu" / "walls.vtu"));
  // Every stage's output exists and parses.
  const FieldsData fields = read_fields((dir / "fields.h5").string());
  CHECK(fields.fields.count("omega_over_Omega") == 1);
  const json stages = load(dir / "stages.json");
  for (const char *stage :
       {"dem", "calibrate", "compare", "report", "convergence"})
    {
      INFO(stage);
      REQUIRE(stages.contains(stage));
      CHECK(stages[stage]["status"] == "done");
    }
  // Every family is tried, the nonlocal fluidity model too (on this small scene
  // its A is not identifiable, which is a status, not a failure).
  REQUIRE(stages.contains("calibrate_nonlocal_fluidity"));
  CHECK(stages["calibrate_nonlocal_fluidity"]["status"] != "failed");
  int laws = 0, predictions = 0;
  for (const auto &entry : fs::directory_iterator(dir / "laws"))
    {
      const json law = load(entry.path());
      CHECK(law.contains("model"));
      CHECK(law.contains("parameters"));
      ++laws;
    }
  for (const auto &entry : fs::directory_iterator(dir / "predictions"))
    {
      const FieldsData p =
        read_fields((entry.path() / "prediction.h5").string());
      CHECK(p.r.size() == fields.r.size());
      ++predictions;
    }
  CHECK(laws >= 1);
  CHECK(predictions == laws);
  const json summary = load(dir / "summary.json");
  for (const char *key : {"scene",
                          "source",
                          "dem",
                          "stages",
                          "models",
                          "fenistein_van_hecke_R_c_surface",
                          "best_model_by_omega_error",
                          "continuum_convergence"})
    CHECK(summary.contains(key));
  CHECK(summary["dem"]["run"]["particle_steps_per_second"].get<double>() > 0);
  // The DEM band's drift between the halves of the averaging interval: the CI
  // scene's 0.3 s hold 6 windows of 0.05 s, fewer than 2 blocks of 0.1 s per
  // half, which compare says (the measure itself is tested in
  // test_band_validation.cc).
  REQUIRE(summary["dem"].contains("steadiness"));
  CHECK(summary["dem"]["steadiness"]
          .value("status", "")
          .find("fewer than 2 blocks") != std::string::npos);
  // The CI scene's packing fills its 10 mm cell to within half a diameter
  // (how the height is measured: test_band_validation.cc).
  const json &fill = summary["dem"]["fill_height"];
  REQUIRE(fill.value("status", "") == "ok");
  CHECK(fill["measured_m"].get<double>() == Approx(0.010).margin(0.0011));
  CHECK(fill["matches"].get<bool>());
  // The validation block of every model, with the mesh check of its W: each
  // prediction is repeated on the mesh refined once less.
  for (const auto &[name, m] : summary["models"].items())
    {
      INFO(name);
      const json &v = m["validation"];
      CHECK(v.contains("heights"));
      CHECK(
        fs::exists(dir / "predictions" / name / "coarser" / "prediction.h5"));
      if (v.contains("W_mesh_change_percent"))
        CHECK(v["W_mesh_converged"].get<bool>() ==
              (v["W_mesh_change_percent"].get<double>() <= 10.0));
    }
  // The publications: of the band measure and of every model; law.json lists
  // its model's.
  CHECK(summary["references"]["band"].size() == 2);
  CHECK(summary["references"]["models"]["nonlocal_fluidity"][0]
          .get<std::string>()
          .find("Henann") != std::string::npos);
  // law.json: a flow family chosen by its flow AIC, with the method and the FE
  // solves recorded.
  {
    const json law = load(dir / "law.json");
    CHECK(law["references"] ==
          summary["references"]["models"][law["model"].get<std::string>()]);
    INFO(law.dump().substr(0, 400));
    if (law["fit"].value("method", "").rfind("flow", 0) == 0)
      {
        CHECK(law["fit"]["fe_solves"].get<int>() > 0);
        CHECK(law["fit"].contains("objective"));
        CHECK(law["fit"]["selected_by"].get<std::string>().find(
                "lowest flow aic") != std::string::npos);
      }
    int flow_fitted = 0;
    for (const auto &m : law::flow_family_names())
      if (fs::exists(dir / "laws" / (m + ".json")))
        flow_fitted += load(dir / "laws" / (m + ".json"))["fit"]
                         .value("method", "")
                         .rfind("flow", 0) == 0;
    CHECK(flow_fitted >= 1);
  }
  // Each of the seed's six claims is a row: the statement, our measure, and
  // whether it holds (true, false, or null with the reason).
  {
    int with_claims = 0;
    for (const auto &entry : fs::directory_iterator(dir / "laws"))
      {
        const json law = load(entry.path());
        if (!law.contains("claims"))
          continue;
        ++with_claims;
        CHECK(law["claims"].size() == 6);
        for (const auto &[name, claim] : law["claims"].items())
          {
            INFO(entry.path().filename().string() << " " << name);
            REQUIRE(claim.contains("verdict"));
            const json &v = claim["verdict"];
            CHECK(!v["seed"].get<std::string>().empty());
            CHECK(!v["measure"].get<std::string>().empty());
            CHECK(
              (v["holds"].is_boolean() ||
               (v["holds"].is_null() && !v["why"].get<std::string>().empty())));
          }
      }
    CHECK(with_claims >= 1);
  }
  for (const auto &[name, m] : summary["models"].items())
    {
      INFO(name);
      CHECK(m.contains("parameters"));
      CHECK(m["surface"].contains("R_c_error_diameters"));
      CHECK(m["omega_over_Omega_error"]["bins"].get<int>() > 10);
    }

  // Calibrated here, predicted there: the transfer scene's DEM, predictions and
  // errors.
  REQUIRE(summary.contains("transfer"));
  const json &t = summary["transfer"]["ci_f04"];
  CHECK(t["Omega"].get<double>() ==
        Approx(2 * summary["scene"]["Omega"].get<double>()).epsilon(1e-12));
  CHECK(t["models"].size() == summary["models"].size());
  CHECK(t["dem_omega_over_Omega_rms_vs_this_scene"].get<double>() >=
        0); // same grid: the collapse measure
  CHECK(fs::exists(dir / "transfer" / "ci_f04" / "fields.h5"));
  // The run's dem/ entries hold there too; its other entries do not (the
  // transfer scene keeps its own rotation rate, above).
  CHECK(load(dir / "transfer" / "ci_f04" /
             "dem_summary.json")["load_balance"] == "adaptive");
  CHECK(load(dir / "dem_summary.json")["load_balance"] == "adaptive");

  // The size study: the same physics on 4/3 of the sector, in the summary and
  // the report.
  REQUIRE(summary.contains("dem_size_study"));
  const json &size = summary["dem_size_study"]["sector_20"];
  CHECK(size["sector_angle_degrees"].get<double>() == 20);
  CHECK(
    size["run"]["mobile_particles"].get<double>() ==
    Approx(4.0 / 3 * summary["dem"]["run"]["mobile_particles"].get<double>())
      .epsilon(0.1));
}

TEST_CASE("pipeline: the report and the ParaView collection",
          "[.][pipeline_report]")
{
  const fs::path dir     = fixture_run_dir();
  const json     summary = load(dir / "summary.json");
  // The report: every figure it references exists; headless Chromium renders
  // it.
  std::ifstream     page(dir / "report" / "index.html");
  std::stringstream html;
  html << page.rdbuf();
  const std::string h       = html.str();
  int               figures = 0;
  const std::regex  img("src=\"([^\"]+)\"");
  for (auto it = std::sregex_iterator(h.begin(), h.end(), img);
       it != std::sregex_iterator();
       ++it)
    {
      INFO((*it)[1]);
      CHECK(fs::exists(dir / "report" / (*it)[1].str()));
      // Every figure also as SVG (print).
      CHECK(fs::exists(
        (dir / "report" / (*it)[1].str()).replace_extension(".svg")));
      ++figures;
    }
  CHECK(figures >= 5);
  // The scripts that drew it are the program's, kept beside the report: the
  // source tree's compare/report.py and scripts/shearband_io.py, byte for byte.
  auto text = [](const fs::path &p) {
    std::ifstream     in(p, std::ios::binary);
    std::stringstream t;
    t << in.rdbuf();
    return t.str();
  };
  const fs::path source(SHEARBAND_SOURCE_DIR);
  CHECK(text(dir / "report" / "report.py") ==
        text(source / "compare" / "report.py"));
  CHECK(text(dir / "report" / "shearband_io.py") ==
        text(source / "scripts" / "shearband_io.py"));
  // No table of raw JSON: the DEM run and the claims are tables.
  CHECK(h.find("{&quot;") == std::string::npos);
  CHECK(h.find("{\"") == std::string::npos);
  // ParaView: the DEM fields and every prediction in one XDMF collection.
  {
    std::ifstream     xmf(dir / "compare.xmf");
    std::stringstream x;
    x << xmf.rdbuf();
    CHECK(x.str().find("CollectionType=\"Spatial\"") != std::string::npos);
    for (const auto &model : summary["models"].items())
      CHECK(x.str().find("predictions/" + model.key() +
                         "/prediction.h5:/fields/omega_over_Omega") !=
            std::string::npos);
  }
  CHECK(h.find("<h2>References</h2>") != std::string::npos);
  CHECK(h.find("Fenistein") != std::string::npos);
  // The DEM cost table holds both system sizes.
  CHECK(h.find(summary["scene"]["name"].get<std::string>() + " (") !=
        std::string::npos);
  CHECK(h.find("sector_20 (") != std::string::npos);
  if (fs::exists("/usr/bin/chromium"))
    {
      const fs::path shot =
        fs::path(test::temp_dir("pipeline_screenshot")) / "report.png";
      const std::string command =
        "/usr/bin/chromium --headless --no-sandbox --disable-gpu --hide-scrollbars "
        "--window-size=1100,3000 --screenshot=" +
        shot.string() + " file://" + (dir / "report" / "index.html").string() +
        " > /dev/null 2>&1";
      CHECK(std::system(command.c_str()) == 0);
      REQUIRE(fs::exists(shot));
      CHECK(fs::file_size(shot) >
            20000); // a rendered page with figures, not a blank one
    }
  else
    {
      WARN(
        "chromium is not installed (scripts/install-deps.sh installs it): the report was not rendered");
    }
}

TEST_CASE(
  "pipeline: a rerun redoes nothing and a changed entry only its stages",
  "[.][pipeline_rerun]")
{
  const fs::path    dir    = fixture_run_dir();
  const json        stages = load(first_run() / "stages.json");
  const std::string scene  = ci_scene();
  std::string       text;
  // A rerun redoes nothing.
  REQUIRE(run_shearband(run_args(dir), &text) == 0);
  const std::regex up_to_date("up to date");
  const int        redone =
    int(std::count(text.begin(), text.end(), '\n')) -
    int(
      std::distance(std::sregex_iterator(text.begin(), text.end(), up_to_date),
                    std::sregex_iterator()));
  INFO(text);
  CHECK(redone == 1); // only the final "[run] done" line
  CHECK(load(dir / "stages.json") == stages);

  // Entries that say only how the engine runs redo nothing either: not the
  // DEM, not the predictions that read the whole scene.
  REQUIRE(run_shearband(run_args(dir,
                                 {"--threads",
                                  "2",
                                  "--set",
                                  "dem/load balance=fixed",
                                  "--set",
                                  "dem/progress interval=7",
                                  "--set",
                                  "dem/checkpoint interval=0.5",
                                  "--set",
                                  "dem/sort interval=50"}),
                        &text) == 0);
  {
    INFO(text);
    CHECK(
      std::count(text.begin(), text.end(), '\n') ==
      std::distance(std::sregex_iterator(text.begin(), text.end(), up_to_date),
                    std::sregex_iterator()) +
        1);
    CHECK(load(dir / "stages.json") == stages);
  }
  // A DEM recorded by an older code, which hashed those entries too, is
  // recognised and recorded under the new hash, not redone.
  {
    const Scene run_scene = read_scene(scene, {size_study, engine_setting});
    REQUIRE(stages["dem"]["hash"] == pipeline::dem_hash(run_scene));
    json old           = stages;
    old["dem"]["hash"] = old["dem"]["started_hash"] =
      pipeline::dem_hash(run_scene, true);
    REQUIRE(old["dem"]["hash"] != stages["dem"]["hash"]);
    write_json_file((dir / "stages.json").string(), old);
    REQUIRE(run_shearband(run_args(dir), &text) == 0);
    INFO(text);
    CHECK(text.find("[run] dem: up to date") != std::string::npos);
    CHECK(load(dir / "stages.json")["dem"]["hash"] == stages["dem"]["hash"]);
  }

  // A prediction left from an earlier run for a family this run did not
  // calibrate is removed, not compared against these fields.
  std::string absent;
  for (const auto &m : law::family_names())
    if (stages["calibrate_" + m]["status"] != "done")
      absent = m;
  if (!absent.empty())
    for (const auto &entry : fs::directory_iterator(dir / "predictions"))
      {
        fs::copy(entry.path(),
                 dir / "predictions" / absent,
                 fs::copy_options::recursive);
        break;
      }

  // A calibration entry changed: the calibration is redone with it, the DEM is
  // not.
  REQUIRE(
    run_shearband(run_args(dir, {"--set", "calibration/flowing fraction=0.3"}),
                  &text) == 0);
  INFO(text);
  if (!absent.empty() &&
      load(dir / "stages.json")["calibrate_" + absent]["status"] != "done")
    {
      INFO(absent);
      CHECK_FALSE(fs::exists(dir / "predictions" / absent));
      CHECK_FALSE(load(dir / "summary.json")["models"].contains(absent));
    }
  CHECK(text.find("[run] dem: up to date") != std::string::npos);
  const json restaged = load(dir / "stages.json");
  CHECK(restaged["dem"] == stages["dem"]);
  CHECK(restaged["calibrate_rate_independent"]["hash"] !=
        stages["calibrate_rate_independent"]["hash"]);
  if (restaged["calibrate_rate_independent"]["status"] == "done")
    CHECK(load(dir / "laws" /
               "rate_independent.json")["fit"]["flowing_bins"]["fraction"]
            .get<double>() == 0.3);

  // A size-study directory from a run with other settings is left out of the
  // comparison.
  {
    const fs::path stale = dir / "size" / "sector_stale";
    fs::remove_all(stale);
    fs::copy(dir / "size" / "sector_20", stale, fs::copy_options::recursive);
    FieldsData f     = read_fields((stale / "fields.h5").string());
    Scene      other = read_scene_from_string(f.scene, "stale");
    other.dem.seed += 1;
    f.scene = scene_to_prm(scene_parameters(), other);
    write_fields((stale / "fields.h5").string(), f);
    std::ostringstream out;
    pipeline::compare(dir.string(), scene_parameters(), out);
    INFO(out.str());
    CHECK(out.str().find("sector_stale left out of the size study") !=
          std::string::npos);
    const json compared = load(dir / "summary.json");
    CHECK_FALSE(compared["dem_size_study"].contains("sector_stale"));
    CHECK(compared["dem_size_study"].contains("sector_20"));
    fs::remove_all(stale);
    pipeline::compare(dir.string(),
                      scene_parameters(),
                      out); // the summary as the run left it
  }
}

TEST_CASE("pipeline: a run killed in the DEM resumes to the same summary",
          "[.][pipeline_resume]")
{
  fixture_run_dir();
  const json        summary = load(first_run() / "summary.json");
  const std::string scene   = ci_scene();
  std::string       text;
  // Killed in the middle of the DEM, then rerun: the same summary (the DEM
  // resumes bitwise from its checkpoint, so every later stage sees the same
  // fields).
  const fs::path killed = test::temp_dir("pipeline_killed");
  const fs::path log =
    fs::path(test::temp_dir("pipeline_killed_log")) / "stderr.txt";
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0)
    {
      std::freopen("/dev/null", "w", stdout);
      std::freopen(log.c_str(), "w", stderr);
      execl(SHEARBAND_BINARY,
            SHEARBAND_BINARY,
            "run",
            scene.c_str(),
            "-o",
            killed.c_str(),
            "--threads",
            "1",
            static_cast<char *>(nullptr));
      std::_Exit(127);
    }
  // Kill it while it shears (after the settling, whose checkpoint it has
  // written).
  auto settled = [&] {
    std::ifstream     f(log);
    std::stringstream t;
    t << f.rdbuf();
    return t.str().find("settled after") != std::string::npos;
  };
  for (int k = 0; k < 1200 && !settled(); ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  CHECK(WIFSIGNALED(status));
  CHECK_FALSE(fs::exists(killed / "summary.json"));
  REQUIRE(run_shearband({"run", scene, "-o", killed.string(), "--threads", "1"},
                        &text) == 0);
  CHECK(text.find("resuming from the checkpoint") != std::string::npos);
  CHECK(comparable(load(killed / "summary.json")) == comparable(summary));

  // Other code (the shearband binary is not this test binary: another digest):
  // every stage but the DEM is redone, and the DEM is reused loudly.
  // --force=STAGE redoes that stage.
  {
    const fs::path out =
      fs::path(test::temp_dir("pipeline_killed_log")) / "other_code.txt";
    auto other_code = [&](const std::string &extra) {
      const std::string command = std::string("'") + SHEARBAND_BINARY +
                                  "' run '" + scene + "' -o '" +
                                  killed.string() + "' --threads 1 " + extra +
                                  " > '" + out.string() + "' 2>&1";
      REQUIRE(std::system(command.c_str()) == 0);
      std::ifstream     f(out);
      std::stringstream t;
      t << f.rdbuf();
      return t.str();
    };
    const std::string first = other_code("");
    INFO(first);
    CHECK(first.find("[run] dem: REUSING a DEM run made by shearband") !=
          std::string::npos);
    CHECK(first.find("calibrate_power_law: up to date") == std::string::npos);
    CHECK(first.find("predict_power_law: up to date") == std::string::npos);
    CHECK(
      load(killed / "summary.json")["source"]["code"].get<std::string>().find(
        "binary ") != std::string::npos);
    CHECK(read_fields((killed / "fields.h5").string()).code.find("git ") !=
          std::string::npos);
    const std::string forced = other_code("--force=calibrate_power_law");
    INFO(forced);
    CHECK(forced.find("[run] dem: REUSING") !=
          std::string::npos); // still the other code's DEM
    CHECK(forced.find("calibrate_power_law: up to date") == std::string::npos);
    CHECK(forced.find("calibrate_rate_independent: up to date") !=
          std::string::npos);
  }
}

TEST_CASE("pipeline: the transfer scenes take the run's engine settings only",
          "[pipeline]")
{
  // How a scene runs is shared by the family; what it is stays its own.
  const std::vector<std::string> sets = {"dem/time step=1e-5",
                                         "dem/end time=4",
                                         "dem/seed=3",
                                         "dem/gravity=1",
                                         "dem/overlap limit=0.3",
                                         "drive/rotation rate=0.04",
                                         " dem / threads = 2",
                                         "dem/load balance=fixed",
                                         "dem/vtu interval=0"};
  CHECK(pipeline::engine_settings(sets) ==
        std::vector<std::string>{"dem/time step=1e-5",
                                 " dem / threads = 2",
                                 "dem/load balance=fixed",
                                 "dem/vtu interval=0"});
  // A transfer scene that cannot run is refused before the DEM starts.
  const fs::path dir = test::temp_dir("pipeline_bad_transfer");
  std::string    text;
  CHECK(run_shearband({"run",
                       ci_scene(),
                       "-o",
                       dir.string(),
                       "--transfer",
                       std::string(SHEARBAND_SOURCE_DIR) + "/inputs/box.prm"},
                      &text) == 2);
  CHECK_FALSE(fs::exists(dir / "checkpoint.h5"));
}
