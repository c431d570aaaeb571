// The command-line program: exit statuses, one-line messages naming the file
// and the entry, nothing written on bad input.
//
// Starting the binary costs ~0.5 s (dynamic linking of deal.II and its ~200
// libraries), so the cases run in-process through shearband::cli::run (the
// whole program but main) and the binary itself is started a few times, in
// parallel, to check what only it can show (exit statuses, stderr).
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/scene_parameters.h"

#ifndef SHEARBAND_BINARY
#  error "tests/CMakeLists.txt must define SHEARBAND_BINARY"
#endif

namespace fs = std::filesystem;

namespace
{

  // A scratch directory that is the working directory while this object lives
  // (the default output directory runs/<scene name>/ is relative to it).
  struct Workdir
  {
    fs::path path, previous;
    Workdir()
    {
      std::string tmpl =
        (fs::temp_directory_path() / "shearband-cli-XXXXXX").string();
      REQUIRE(mkdtemp(tmpl.data()) != nullptr);
      path     = tmpl;
      previous = fs::current_path();
      fs::current_path(path);
    }
    ~Workdir()
    {
      std::error_code ec;
      fs::current_path(previous, ec);
      fs::remove_all(path, ec);
    }
    std::string
    write(const std::string &name, const std::string &text) const
    {
      std::ofstream(path / name) << text;
      return name;
    }
    // Every entry of the directory, for "nothing was written" checks.
    std::vector<std::string>
    listing() const
    {
      std::vector<std::string> names;
      for (const auto &e : fs::recursive_directory_iterator(path))
        names.push_back(fs::relative(e.path(), path).string());
      std::sort(names.begin(), names.end());
      return names;
    }
  };

  struct Result
  {
    int         status = -1;
    std::string out, err;
  };

  // `shearband ARGS...` in-process, in the current working directory.
  Result
  cli(const std::vector<std::string> &args)
  {
    std::ostringstream out, err;
    Result             r;
    r.status = shearband::cli::run(args, out, err);
    r.out    = out.str();
    r.err    = err.str();
    return r;
  }

  std::string
  slurp(const fs::path &p)
  {
    std::ifstream     in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  std::string
  shell_quote(const std::string &s)
  {
    std::string q = "'";
    for (char c : s)
      q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  }

  // Starts the binary once per argument list, all at the same time, each in
  // WORKDIR; stdout/stderr/status are kept outside WORKDIR.
  std::vector<Result>
  binary(const Workdir &wd, const std::vector<std::vector<std::string>> &runs)
  {
    const fs::path io = wd.path.string() + ".io";
    fs::create_directories(io);
    std::string script =
      "cd " + shell_quote(wd.path.string()) + " || exit 99\n";
    for (std::size_t i = 0; i < runs.size(); ++i)
      {
        const std::string base = shell_quote((io / std::to_string(i)).string());
        std::string       cmd  = shell_quote(SHEARBAND_BINARY);
        for (const auto &a : runs[i])
          cmd += " " + shell_quote(a);
        script += "( " + cmd + " >" + base + ".out 2>" + base +
                  ".err; echo $? >" + base + ".status ) &\n";
      }
    script += "wait\n";
    std::ofstream(io / "run.sh") << script;
    const int raw =
      std::system(("sh " + shell_quote((io / "run.sh").string())).c_str());
    REQUIRE(WIFEXITED(raw));
    REQUIRE(WEXITSTATUS(raw) == 0);
    std::vector<Result> results;
    for (std::size_t i = 0; i < runs.size(); ++i)
      {
        Result         r;
        const fs::path base = io / std::to_string(i);
        r.status            = std::stoi(slurp(base.string() + ".status"));
        r.out               = slurp(base.string() + ".out");
        r.err               = slurp(base.string() + ".err");
        results.push_back(r);
      }
    fs::remove_all(io);
    return results;
  }

  bool
  contains(const std::string &s, const std::string &part)
  {
    return s.find(part) != std::string::npos;
  }

  // A failed run of bad input: status 2, nothing on stdout, exactly one line on
  // stderr naming FILE (if given) and ENTRY.
  void
  check_refused(const Result      &r,
                const std::string &file,
                const std::string &entry)
  {
    INFO("stderr: " << r.err);
    CHECK(r.status == 2);
    CHECK(r.out.empty());
    REQUIRE(!r.err.empty());
    CHECK(r.err.back() == '\n');
    CHECK(r.err.find('\n') == r.err.size() - 1); // exactly one line
    CHECK(r.err.rfind("shearband: ", 0) == 0);
    if (!file.empty())
      CHECK(contains(r.err, file));
    CHECK(contains(r.err, "'" + entry + "'"));
  }

  // `shearband dem scene.prm EXTRA...` with TEXT as the scene is refused and
  // leaves the working directory as it was (no runs/, no -o directory).
  void
  expect_bad_input(const std::string              &text,
                   const std::string              &entry,
                   const std::vector<std::string> &extra      = {},
                   bool                            names_file = true)
  {
    Workdir           wd;
    const std::string file   = wd.write("scene.prm", text);
    const auto        before = wd.listing();
    for (const bool with_o : {false, true})
      {
        std::vector<std::string> args = {"dem", file};
        if (with_o)
          args.insert(args.end(), {"-o", "out"});
        args.insert(args.end(), extra.begin(), extra.end());
        check_refused(cli(args), names_file ? file : "", entry);
        CHECK(wd.listing() == before);
        CHECK_FALSE(fs::exists(wd.path / "runs"));
        CHECK_FALSE(fs::exists(wd.path / "out"));
      }
  }

} // namespace

TEST_CASE(
  "cli: bad input exits 2 with one line naming file and entry, writes nothing",
  "[cli]")
{
  SECTION("unknown entry")
  {
    expect_bad_input("subsection dem\n set time stepp = 1e-5\nend\n",
                     "dem/time stepp");
  }
  SECTION("value out of range")
  {
    expect_bad_input("subsection geometry\n set sector angle = 720\nend\n",
                     "geometry/sector angle");
  }
  SECTION("averaging starts after the run ends")
  {
    expect_bad_input(
      "subsection dem\n set end time = 0.1\nend\nsubsection averaging\n set start time = 1.5\nend\n",
      "averaging/start time");
  }
  SECTION("R_i >= R_s")
  {
    expect_bad_input("subsection geometry\n set inner radius = 0.1\nend\n",
                     "geometry/inner radius");
  }
  SECTION("negative radius")
  {
    expect_bad_input("subsection particles\n set radius max = -1\nend\n",
                     "particles/radius max");
  }
  SECTION("time step too large")
  {
    expect_bad_input("subsection dem\n set time step = 1e-3\nend\n",
                     "dem/time step");
  }
  SECTION("unreadable initial file")
  {
    expect_bad_input(
      "subsection particles\n set initial file = missing.dump\nend\n",
      "particles/initial file");
  }
  SECTION("malformed line")
  {
    expect_bad_input("subsection dem\n set time step 1e-5\nend\n",
                     "dem/time step");
  }
  SECTION("--set without '='")
  {
    expect_bad_input("", "dem/time step", {"--set", "dem/time step"}, false);
  }
  SECTION("--set of an unknown path")
  {
    expect_bad_input("", "dem/time stp", {"--set", "dem/time stp=1e-5"}, false);
  }
  SECTION("--set of a bad value")
  {
    expect_bad_input("",
                     "geometry/outer radius",
                     {"--set=geometry/outer radius=-0.05"},
                     false);
  }
  SECTION("--threads 0")
  {
    expect_bad_input("", "dem/threads", {"--threads", "0"}, false);
  }
  SECTION("a scene file that does not exist")
  {
    Workdir      wd;
    const Result r = cli({"dem", "nothere.prm"});
    INFO(r.err);
    CHECK(r.status == 2);
    CHECK(contains(r.err, "nothere.prm"));
    CHECK(wd.listing().empty());
  }
  SECTION("--resume without a checkpoint")
  {
    Workdir wd;
    wd.write("s.prm", "");
    const Result r = cli({"dem", "s.prm", "-o", "out", "--resume"});
    INFO(r.err);
    CHECK(r.status == 2);
    CHECK(contains(r.err, "checkpoint"));
    CHECK_FALSE(fs::exists(wd.path / "out"));
  }
}

TEST_CASE("cli: params, stages not built yet, usage", "[cli]")
{
  Workdir wd;
  SECTION("params lists every parameter, with a scene's values")
  {
    Result r = cli({"params"});
    INFO(r.err);
    CHECK(r.status == 0);
    CHECK(contains(r.out, "set split radius = 0.085"));
    CHECK(contains(r.out, "subsection averaging"));
    CHECK(contains(r.out, "[m]"));
    CHECK(contains(r.out, "Allowed:"));
    wd.write("s.prm", "subsection geometry\n set split radius = 0.09\nend\n");
    r = cli({"params", "s.prm", "--set", "dem/seed=7"});
    CHECK(r.status == 0);
    CHECK(contains(r.out, "set split radius = 0.09"));
    CHECK(contains(r.out, "set seed = 7"));
    // What the engine derives: t_c of two mean spheres of the default law
    // (k = 100 N/m, gamma_n = 0.002 kg/s, a = 1.1 mm, 2000 kg/m^3), the
    // closed form of a damped oscillator of the reduced mass.
    {
      const double m   = 4.0 / 3.0 * M_PI * std::pow(1.1e-3, 3) * 2000,
                   m_r = m / 2;
      const double omega =
        std::sqrt(100 / m_r - std::pow(0.002 / (2 * m_r), 2));
      const std::string key = "#   contact duration t_c = ";
      const auto        at  = r.out.find(key);
      REQUIRE(at != std::string::npos);
      const double t_c = std::stod(r.out.substr(at + key.size()));
      CHECK(t_c == Approx(M_PI / omega).epsilon(1e-9));
      CHECK(contains(r.out, "(t_c / 50)"));
    }
    wd.write("bad.prm", "subsection geometry\n set split radius = x\nend\n");
    r = cli({"params", "bad.prm"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "bad.prm:2: entry 'geometry/split radius'"));
  }
  SECTION("stages check their arguments before doing anything")
  {
    wd.write("s.prm", "");
    wd.write("fields.h5", "");
    wd.write("law.json", "{}");
    const Result no_fields = cli({"compare", "."});
    CHECK(no_fields.status == 2);
    CHECK(contains(no_fields.err, "fields.h5")); // here an empty file, not HDF5
    CHECK_FALSE(fs::exists(wd.path / "runs"));
    CHECK(cli({"average", "missing"}).status == 2);
    CHECK(cli({"average", "."}).status == 2); // a directory without snapshots
    CHECK(cli({"calibrate", "missing.h5"}).status == 2);
    CHECK(cli({"calibrate", "fields.h5", "--model", "mu_of_I"}).status ==
          2); // an empty file, not HDF5
    CHECK(cli({"calibrate", "fields.h5", "--model", "nonsense"}).status == 2);
    CHECK(cli({"predict", "s.prm"}).status == 2); // no --law
    CHECK(cli({"predict", "s.prm", "--law", "nolaw.json"}).status == 2);
    const Result bad_law =
      cli({"predict", "s.prm", "--law", "law.json"}); // "{}": no model
    CHECK(bad_law.status == 2);
    CHECK(contains(bad_law.err, "law.json: entry 'model': missing"));
    CHECK(cli({"run", "s.prm", "--set", "dem/seed=-1"}).status == 2);
    CHECK(cli({"compare", "s.prm"}).status == 2); // not a directory
  }
  SECTION("usage, help and version")
  {
    Result r = cli({});
    CHECK(r.status == 0);
    CHECK(contains(r.out, "Usage: shearband"));
    CHECK(cli({"--help"}).status == 0);
    // Per command: its own lines of the usage and the options, not the other
    // commands'.
    r = cli({"dem", "--help"});
    CHECK(r.status == 0);
    CHECK(contains(r.out, "  dem SCENE.prm"));
    CHECK_FALSE(contains(r.out, "  predict SCENE.prm"));
    CHECK(contains(r.out, "Options:"));
    r = cli({"run", "-h"});
    CHECK(contains(r.out, "--force[=STAGE]"));
    CHECK_FALSE(contains(r.out, "  dem SCENE.prm"));
    r = cli({"--version"});
    CHECK(r.status == 0);
    CHECK(contains(r.out, "shearband "));
    CHECK(contains(r.out, "git "));
    // params --format json: every declared parameter, with the scene's value.
    r =
      cli({"params",
           std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_quick.prm",
           "--format",
           "json"});
    REQUIRE(r.status == 0);
    const auto params = nlohmann::json::parse(r.out);
    CHECK(params.size() ==
          shearband::parameter_paths(shearband::scene_parameters()).size());
    CHECK(params["dem/end time"]["value"] == "24");
    CHECK(params["dem/end time"]["default"] == "1");
    CHECK(contains(params["dem/end time"]["doc"].get<std::string>(), "[s]"));
    CHECK(cli({"params", "--format", "yaml"}).status == 2);
    r = cli({"frobnicate"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "frobnicate"));
    wd.write("s.prm", "");
    r = cli({"dem", "s.prm", "--frobnicate"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "--frobnicate"));
    CHECK(cli({"dem"}).status == 2);
    CHECK(cli({"dem", "s.prm", "-o"}).status == 2);
    CHECK(cli({"dem", "a.prm", "b.prm"}).status == 2);
    CHECK_FALSE(fs::exists(wd.path / "runs"));
  }
}

TEST_CASE("cli: the shearband binary's exit statuses and messages", "[cli]")
{
  Workdir wd;
  wd.write("bad.prm", "subsection dem\n  set time stepp = 1e-5\nend\n");
  wd.write("fields.h5", "");
  const auto before = wd.listing();
  const auto r =
    binary(wd, {{"dem", "bad.prm"}, {"params"}, {"calibrate", "fields.h5"}});
  check_refused(r[0], "bad.prm:2", "dem/time stepp");
  CHECK(wd.listing() == before); // nothing written: no runs/bad/
  CHECK(r[1].status == 0);
  CHECK(contains(r[1].out, "set split radius = 0.085"));
  CHECK(r[2].status == 2);
  CHECK(contains(r[2].err, "fields.h5: cannot open as an HDF5 file"));
}

TEST_CASE(
  "cli: a truncated or lying Gmsh mesh is refused before it is read, in bounded memory",
  "[cli]")
{
  Workdir           wd;
  const std::string law = wd.write(
    "law.json",
    R"({"model": "power_law", "parameters": {"mu_ref": 0.4, "gamma_dot_ref": 1.0, "n": 0.5}})");
  const std::string scene =
    std::string(SHEARBAND_SOURCE_DIR) + "/inputs/couette.prm";
  const std::string head = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
  const std::vector<std::pair<std::string, std::string>> meshes = {
    {head + "$Nodes\n", "no count line"}, // truncated after $Nodes
    {head + "$Nodes\n1000000000000\n1 0.05 0 0\n",
     "more than a file of"}, // a count the file cannot hold
    {head + "$Nodes\n2\n1 0.05 0 0\n2 0.06 0 0\n",
     "not closed by $EndNodes"}, // cut inside the section
    {"$MeshFormat\n4.1 1 8\n$EndMeshFormat\n", "binary"},
    {"$Nodes\n", "does not start with $MeshFormat"}};
  for (const auto &[text, why] : meshes)
    {
      const std::string mesh = wd.write("bad.msh", text);
      // 4 GB of address space: the unchecked reader grew to 23 GB on the first
      // of these.
      const std::string cmd =
        "ulimit -v 4000000; " + shell_quote(SHEARBAND_BINARY) + " predict " +
        shell_quote(scene) + " --law " + shell_quote(law) + " -o out --set " +
        shell_quote("continuum/mesh file=" + mesh) + " > out.txt 2> err.txt";
      const int raw = std::system(("bash -c " + shell_quote(cmd)).c_str());
      INFO(text << " -> " << slurp("err.txt"));
      REQUIRE(WIFEXITED(raw));
      CHECK(WEXITSTATUS(raw) == 2);
      CHECK(contains(slurp("err.txt"), why));
      CHECK(contains(slurp("err.txt"), "'continuum/mesh file'"));
      CHECK_FALSE(fs::exists(wd.path / "out" / "prediction.h5"));
    }
}

TEST_CASE(
  "cli: a particle count the cell or the memory cannot hold is refused up front",
  "[cli]")
{
  Workdir           wd;
  const std::string scene =
    std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_ci.prm";
  // 3e7 and 2e9 ended in std::bad_alloc after 20-40 s; 1e5 named
  // particles/initial file.
  const std::vector<std::pair<std::string, std::string>> cases = {
    {"2000000000", "GB (512 bytes each), more than the"},
    {"30000000", "GB (512 bytes each), more than the"},
    {"100000", "do not fit this cell"}};
  for (const auto &[number, why] : cases)
    {
      // 4 GB of address space: the refusal must come before the allocation.
      const std::string cmd =
        "ulimit -v 4000000; " + shell_quote(SHEARBAND_BINARY) + " dem " +
        shell_quote(scene) + " -o out --set " +
        shell_quote("particles/number=" + number) + " > out.txt 2> err.txt";
      const int raw = std::system(("bash -c " + shell_quote(cmd)).c_str());
      INFO(number << " -> " << slurp("err.txt"));
      REQUIRE(WIFEXITED(raw));
      CHECK(WEXITSTATUS(raw) == 2);
      CHECK(contains(slurp("err.txt"), why));
      CHECK(contains(slurp("err.txt"), "'particles/number'"));
      CHECK_FALSE(contains(slurp("err.txt"), "initial file"));
      CHECK_FALSE(fs::exists(wd.path / "out")); // a refused run leaves nothing
    }
}

TEST_CASE(
  "cli: a second writer into one output directory is refused while the first runs",
  "[cli]")
{
  Workdir           wd;
  const std::string scene =
    std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_ci.prm";
  const std::vector<std::string> dem = {"dem",
                                        scene,
                                        "-o",
                                        "shared",
                                        "--quiet",
                                        "--threads",
                                        "1",
                                        "--set",
                                        "averaging/enabled=false",
                                        "--set",
                                        "dem/end time=0.05"};
  const auto                     r   = binary(wd, {dem, dem});
  INFO("first: " << r[0].status << " " << r[0].err << "second: " << r[1].status
                 << " " << r[1].err);
  // Exactly one ran; the other was refused up front, naming the directory and
  // the holder.
  REQUIRE(r[0].status + r[1].status == 2);
  const Result &refused = r[0].status == 2 ? r[0] : r[1];
  CHECK(contains(refused.err, "shared"));
  CHECK(contains(refused.err, "in use by another shearband process"));
  CHECK(fs::exists(wd.path / "shared" / "checkpoint.h5"));
  // Once the first has ended, the directory is free again.
  const auto again = binary(wd,
                            {{"dem",
                              scene,
                              "-o",
                              "shared",
                              "--quiet",
                              "--threads",
                              "1",
                              "--resume",
                              "--set",
                              "averaging/enabled=false",
                              "--set",
                              "dem/end time=0.06"}});
  INFO(again[0].err);
  CHECK(again[0].status == 0);
}

TEST_CASE(
  "cli: --resume refuses a scene whose physics differs from the checkpoint's, naming the entry",
  "[cli]")
{
  Workdir           wd;
  const std::string scene =
    std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_ci.prm";
  const std::vector<std::string> base = {"dem",
                                         scene,
                                         "-o",
                                         "run",
                                         "--quiet",
                                         "--threads",
                                         "1",
                                         "--set",
                                         "averaging/enabled=false"};
  auto                           with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  REQUIRE(binary(wd, {with({"--set", "dem/end time=0.03"})})[0].status == 0);
  const std::string before = slurp(wd.path / "run" / "dem_summary.json");
  REQUIRE_FALSE(before.empty());
  for (const auto &[entry, value] :
       std::vector<std::pair<std::string, std::string>>{
         {"dem/gravity", "5"},
         {"drive/rotation rate", "0.04"},
         {"dem/seed", "7"},
         {"geometry/wall coverage", "0.5"}})
    {
      const auto r = binary(wd,
                            {with({"--resume",
                                   "--set",
                                   "dem/end time=0.04",
                                   "--set",
                                   entry + "=" + value})});
      INFO(entry << ": " << r[0].err);
      check_refused(r[0], "", entry);
      CHECK(contains(r[0].err, "--resume with"));
      CHECK(slurp(wd.path / "run" / "dem_summary.json") ==
            before); // the run directory is untouched
    }
  // The run's length and its performance knobs may change.
  const auto longer = binary(
    wd,
    {with(
      {"--resume", "--set", "dem/end time=0.04", "--set", "dem/skin=0.0004"})});
  INFO(longer[0].err);
  CHECK(longer[0].status == 0);
}

TEST_CASE("cli: refusals found while a run prepares write nothing either",
          "[cli]")
{
  Workdir           wd;
  const std::string scene =
    std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_ci.prm";
  const auto before = wd.listing();
  // run --threads abc: refused before stages.json (or anything else) is
  // written.
  check_refused(cli({"run", scene, "-o", "out", "--threads", "abc"}),
                "--threads",
                "dem/threads");
  CHECK(wd.listing() == before);
  // An initial file with a particle outside the cell is found while the DEM
  // prepares: the run directory it had created is removed again.
  const std::string dump = wd.write(
    "outside.dump",
    "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp fm\n"
    "-1 1\n-1 1\n0 1\nITEM: ATOMS id x y z radius\n1 0.5 0.5 0.5 0.001\n");
  const auto   after_dump = wd.listing();
  const Result r =
    cli({"dem", scene, "-o", "out", "--set", "particles/initial file=" + dump});
  check_refused(r, dump, "particles/initial file");
  CHECK(wd.listing() == after_dump);
  CHECK_FALSE(fs::exists(wd.path / "out"));
}
