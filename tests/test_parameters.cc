// The parameter layer: scene files -> Scene, and every kind of bad input.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "app/scene_parameters.h"
#include "common/contact_law.h"
#include "common/errors.h"

namespace fs = std::filesystem;
using namespace shearband;

namespace
{

  // A fresh directory under /tmp, removed at the end of the test.
  struct TempDir
  {
    fs::path path;
    TempDir()
    {
      std::string tmpl =
        (fs::temp_directory_path() / "shearband-param-XXXXXX").string();
      REQUIRE(mkdtemp(tmpl.data()) != nullptr);
      path = tmpl;
    }
    ~TempDir()
    {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
    std::string
    write(const std::string &name, const std::string &text) const
    {
      const fs::path p = path / name;
      std::ofstream(p) << text;
      return p.string();
    }
  };

  // Reads TEXT as a scene file and expects an InputError naming ENTRY (and the
  // file); returns its message.
  std::string
  input_error(const std::string              &text,
              const std::string              &entry,
              const std::vector<std::string> &overrides = {})
  {
    TempDir           dir;
    const std::string file = dir.write("bad.prm", text);
    try
      {
        read_scene(file, overrides);
      }
    catch (const InputError &e)
      {
        const std::string what = e.what();
        INFO(what);
        CHECK(e.entry() == entry);
        if (!entry.empty())
          CHECK(what.find("'" + entry + "'") != std::string::npos);
        CHECK(what.find('\n') == std::string::npos);
        if (overrides.empty())
          CHECK(what.find(file) != std::string::npos);
        return what;
      }
    FAIL("no InputError for entry " << entry);
    return "";
  }

  bool
  contains(const std::string &s, const std::string &part)
  {
    return s.find(part) != std::string::npos;
  }

} // namespace

TEST_CASE("params: reading scene files", "[param]")
{
  SECTION("an empty scene file gives the defaults of scene.h")
  {
    TempDir           dir;
    const std::string file = dir.write("empty_scene.prm", "# nothing set\n\n");
    const Scene       s    = read_scene(file, {});
    const Scene       d;
    CHECK(s.name == "empty_scene");
    CHECK(s.file == file);
    CHECK(s.geometry.type == d.geometry.type);
    CHECK(s.geometry.inner_radius == d.geometry.inner_radius);
    CHECK(s.geometry.split_radius == d.geometry.split_radius);
    CHECK(s.geometry.outer_radius == d.geometry.outer_radius);
    CHECK(s.geometry.box_lx == d.geometry.box_lx);
    CHECK(s.geometry.box_ly == d.geometry.box_ly);
    CHECK(s.geometry.wall_coverage == d.geometry.wall_coverage);
    CHECK(s.particles.number == d.particles.number);
    CHECK(s.particles.radius_min == d.particles.radius_min);
    CHECK(s.particles.initial_file.empty());
    CHECK(s.contact.normal_damping == d.contact.normal_damping);
    CHECK(s.dem.time_step == 0.0);
    CHECK(s.dem.seed == d.dem.seed);
    CHECK(s.dem.threads == d.dem.threads);
    CHECK(s.dem.sort_interval == d.dem.sort_interval);
    CHECK(s.averaging.enabled == d.averaging.enabled);
    CHECK(s.averaging.kernel == d.averaging.kernel);
    CHECK(s.continuum.pressure == d.continuum.pressure);
    CHECK(s.output_directory.empty());
    // Scene::text holds every parameter.
    for (const auto &path : parameter_paths(scene_parameters()))
      {
        const auto name = path.substr(path.rfind('/') + 1);
        INFO(path);
        CHECK(contains(s.text, "set " + name));
      }
  }
  SECTION("the stable paths of DESIGN.md §6 are all declared")
  {
    const auto                  paths = parameter_paths(scene_parameters());
    const std::set<std::string> declared(paths.begin(), paths.end());
    CHECK(declared.size() == paths.size()); // each declared once
    for (const char *p : {"geometry/type",
                          "geometry/inner radius",
                          "geometry/split radius",
                          "geometry/outer radius",
                          "geometry/fill height",
                          "geometry/sector angle",
                          "geometry/box size",
                          "geometry/bottom",
                          "particles/number",
                          "particles/mean radius",
                          "particles/radius min",
                          "particles/radius max",
                          "particles/density",
                          "particles/initial file",
                          "contact/normal stiffness",
                          "contact/normal damping",
                          "contact/friction",
                          "contact/tangential stiffness",
                          "contact/tangential damping",
                          "drive/rotation rate",
                          "dem/time step",
                          "dem/end time",
                          "dem/gravity",
                          "dem/checkpoint interval",
                          "dem/snapshot interval",
                          "dem/seed",
                          "dem/threads",
                          "averaging/start time",
                          "averaging/kernel",
                          "averaging/dr",
                          "averaging/dz",
                          "averaging/width",
                          "continuum/degree",
                          "continuum/refinements",
                          "continuum/pressure",
                          "continuum/constant pressure",
                          "continuum/bulk density",
                          "output/directory"})
      {
        INFO(p);
        CHECK(declared.count(p) == 1);
      }
  }
  SECTION("values from the file, then --set overrides")
  {
    TempDir           dir;
    const std::string file =
      dir.write("cell.prm",
                "subsection geometry\n"
                "  set type         = couette   # a comment\n"
                "  set bottom       = rough\n"
                "  set inner radius = 0.02\n"
                "  set box size     = 0.05, 0.06\n"
                "end\n"
                "SUBSECTION dem\n"
                "  set time step = 1e-5\n"
                "  set   seed   =   42\n"
                "  set end time = \\\n"
                "      2.5\n"
                "END\n"
                "subsection averaging\n"
                "  set enabled = false\n"
                "  set kernel = gaussian\n"
                "end\n");
    const Scene s = read_scene(file,
                               {"dem/time step=2e-5",
                                "dem/threads = 2",
                                "output / directory=out/x"});
    CHECK(s.name == "cell");
    CHECK(s.geometry.type == GeometryType::couette);
    CHECK(s.geometry.bottom == BottomType::rough);
    CHECK(s.geometry.inner_radius == 0.02);
    CHECK(s.geometry.box_lx == 0.05);
    CHECK(s.geometry.box_ly == 0.06);
    CHECK(s.dem.time_step == 2e-5); // --set wins over the file
    CHECK(s.dem.seed == 42);
    CHECK(s.dem.end_time == 2.5);
    CHECK(s.dem.threads == 2);
    CHECK_FALSE(s.averaging.enabled);
    CHECK(s.averaging.kernel == AveragingKernel::gaussian);
    CHECK(s.output_directory == "out/x");
    CHECK(contains(s.text, "2e-5"));
    CHECK_FALSE(contains(s.text, "1e-5"));

    // Scene::text reads back to the same scene.
    const Scene again = read_scene_from_string(s.text, "again.prm");
    CHECK(again.name == "again");
    CHECK(again.text == s.text);
    CHECK(again.dem.time_step == s.dem.time_step);
    CHECK(again.geometry.box_ly == s.geometry.box_ly);
    CHECK(again.output_directory == s.output_directory);
    for (const auto &path : parameter_paths(scene_parameters()))
      {
        INFO(path);
        CHECK(parameter_value(scene_parameters(), again, path) ==
              parameter_value(scene_parameters(), s, path));
      }
    // And so does scene_to_prm.
    const Scene third =
      read_scene_from_string(scene_to_prm(scene_parameters(), s), "third.prm");
    for (const auto &path : parameter_paths(scene_parameters()))
      {
        INFO(path);
        CHECK(parameter_value(scene_parameters(), third, path) ==
              parameter_value(scene_parameters(), s, path));
      }
  }
  SECTION("print_parameters lists every entry with range, unit and default")
  {
    std::ostringstream out;
    print_parameters(scene_parameters(), out, nullptr);
    const std::string text = out.str();
    CHECK(contains(text, "set split radius = 0.085"));
    CHECK(contains(text, "Radius R_i of the inner cylinder, at rest [m]"));
    CHECK(contains(text, "a real number v with 0 < v <= 360"));
    CHECK(contains(text, "one of split_bottom, couette, box"));
    for (const auto &path : parameter_paths(scene_parameters()))
      {
        INFO(path);
        CHECK(contains(text, "set " + path.substr(path.rfind('/') + 1) + " ="));
      }
    // Every documentation text ends with its unit in brackets.
    std::istringstream       lines(text);
    std::string              line, previous;
    int                      entries = 0;
    std::vector<std::string> block;
    while (std::getline(lines, line))
      {
        if (line.rfind("  set ", 0) == 0)
          {
            ++entries;
            // The block is: documentation lines, then the "Allowed: ..." lines.
            std::string doc;
            for (const auto &b : block)
              {
                if (contains(b, "# Allowed:"))
                  break;
                doc += b;
              }
            INFO(line << " / " << doc);
            REQUIRE(!doc.empty());
            CHECK(doc.back() == ']');
            block.clear();
          }
        else if (line.rfind("  #", 0) == 0)
          {
            block.push_back(line);
          }
        else
          {
            block.clear();
          }
      }
    CHECK(entries ==
          static_cast<int>(parameter_paths(scene_parameters()).size()));

    // The printout is itself a scene file; with a scene its values are printed.
    TempDir     dir;
    const Scene s = read_scene(
      dir.write("a.prm",
                "subsection geometry\n set fill height = 0.05\nend\n"));
    std::ostringstream cur;
    print_parameters(scene_parameters(), cur, &s);
    CHECK(contains(cur.str(), "set fill height = 0.05"));
    CHECK(contains(cur.str(),
                   "# Default: 0.036 (changed)\n  set fill height = 0.05\n"));
    const Scene back = read_scene_from_string(cur.str(), "printed.prm");
    CHECK(back.geometry.fill_height == 0.05);
  }
  SECTION("JSON scene files")
  {
    TempDir           dir;
    const std::string file = dir.write(
      "j.json",
      "{\"geometry\": {\"fill height\": 0.04, \"type\": \"split_bottom\"},\n"
      " \"dem\": {\"time step\": {\"value\": \"1e-5\"}}}\n");
    const Scene s = read_scene(file);
    CHECK(s.name == "j");
    CHECK(s.geometry.fill_height == 0.04);
    CHECK(s.dem.time_step == 1e-5);
    const std::string bad =
      dir.write("b.json", "{\"dem\": {\"time stepp\": 1}}");
    CHECK_THROWS_AS(read_scene(bad), InputError);
  }
  SECTION("check_scene refuses a bad Scene built in code")
  {
    Scene s;
    CHECK_NOTHROW(check_scene(scene_parameters(), s, "code"));
    s.averaging.dr = 0;
    CHECK_THROWS_AS(check_scene(scene_parameters(), s, "code"), InputError);
    s                       = Scene();
    s.geometry.inner_radius = s.geometry.split_radius;
    try
      {
        check_scene(scene_parameters(), s, "code");
        FAIL("no InputError");
      }
    catch (const InputError &e)
      {
        CHECK(e.entry() == "geometry/inner radius");
      }
  }
}

TEST_CASE(
  "params: bad input throws one-line InputError naming the file and the entry",
  "[param]")
{
  SECTION("unknown entry or subsection")
  {
    const auto m = input_error("subsection dem\n  set time stepp = 1e-5\nend\n",
                               "dem/time stepp");
    CHECK(contains(m, ":2:"));                 // the line number
    CHECK(contains(m, "time step, end time")); // what is known there
    input_error("subsection dems\n  set time step = 1e-5\nend\n", "dems");
    input_error("set time step = 1e-5\n", "time step");
  }
  SECTION("a value out of range or not matching the pattern")
  {
    auto m = input_error("subsection geometry\n  set sector angle = 400\nend\n",
                         "geometry/sector angle");
    CHECK(contains(m, "0 < v <= 360"));
    CHECK(contains(m, "[degrees]"));
    // The seed's R_i = 14.7 mm and a_max = 1.56 mm: the cut-off 2 a_max + skin
    // = 3.34 mm needs R_i sin(phi) >= 3.34 mm, i.e. phi >= 13.1 degrees.
    m = input_error("subsection geometry\n  set sector angle = 7.5\nend\n",
                    "geometry/sector angle");
    CHECK(contains(m, "1.92 mm across"));
    CHECK(contains(m, "at least 13.1 degrees"));
    CHECK_NOTHROW(read_scene_from_string(
      "subsection geometry\n  set sector angle = 13.2\nend\n", "t.prm"));
    m = input_error("subsection geometry\n  set type = ring\nend\n",
                    "geometry/type");
    CHECK(contains(m, "split_bottom, couette, box"));
    input_error("subsection dem\n  set threads = 0\nend\n", "dem/threads");
    input_error("subsection dem\n  set seed = 1.5\nend\n", "dem/seed");
    input_error("subsection geometry\n  set box size = 0.04\nend\n",
                "geometry/box size");
    input_error("subsection averaging\n  set dr = 0\nend\n", "averaging/dr");
    input_error("subsection averaging\n  set dz = -1\nend\n", "averaging/dz");
    input_error("subsection contact\n  set friction = abc\nend\n",
                "contact/friction");
    input_error("subsection continuum\n  set nonlinear solver = ida\nend\n",
                "continuum/nonlinear solver");
    input_error(
      "subsection continuum\n  set fallback order = continuation, bisection\nend\n",
      "continuum/fallback order");
    m = input_error(
      "subsection continuum\n  set fallback order = picard, sequencing, picard\nend\n",
      "continuum/fallback order");
    CHECK(contains(m, "'picard' appears twice"));
    const Scene s = read_scene_from_string(
      "subsection continuum\n  set nonlinear solver = kinsol\n  set fallback order = sequencing\nend\n",
      "t.prm");
    CHECK(s.continuum.nonlinear_solver == NonlinearSolver::kinsol);
    CHECK(s.continuum.fallback_order == "sequencing");
  }
  SECTION("a negative radius")
  {
    const auto m =
      input_error("subsection geometry\n  set inner radius = -0.01\nend\n",
                  "geometry/inner radius");
    CHECK(contains(m, "0 < v"));
    CHECK(contains(m, "[m]"));
    input_error("subsection particles\n  set radius min = -1e-3\nend\n",
                "particles/radius min");
  }
  SECTION("R_i >= R_s and other inconsistent geometry")
  {
    auto m =
      input_error("subsection geometry\n  set inner radius = 0.09\nend\n",
                  "geometry/inner radius");
    CHECK(contains(m, "geometry/split radius"));
    input_error("subsection geometry\n  set split radius = 0.2\nend\n",
                "geometry/split radius");
    input_error(
      "subsection geometry\n set type = couette\n set bottom = rough\n"
      " set inner radius = 0.2\nend\n",
      "geometry/inner radius");
    input_error("subsection geometry\n set type = couette\nend\n",
                "geometry/bottom");
    input_error("subsection geometry\n  set fill height = 0.002\nend\n",
                "geometry/fill height");
    input_error("subsection particles\n  set mean radius = 2e-3\nend\n",
                "particles/mean radius");
    input_error("subsection particles\n  set radius min = 2e-3\nend\n",
                "particles/radius min");
    // A --set override is named as the source.
    m = input_error("", "geometry/inner radius", {"geometry/inner radius=0.1"});
    CHECK(m.rfind("--set", 0) == 0);
  }
  SECTION("a time step above t_c/10, and an overdamped contact")
  {
    const Scene  d;
    const double t_c = scene_contact_duration(d.contact.normal_stiffness,
                                              d.contact.normal_damping,
                                              d.particles.mean_radius,
                                              d.particles.density);
    REQUIRE(std::isfinite(t_c));
    char ok[100], too_large[100];
    std::snprintf(ok,
                  sizeof ok,
                  "subsection dem\n set time step = %.6g\nend\n",
                  0.099 * t_c);
    std::snprintf(too_large,
                  sizeof too_large,
                  "subsection dem\n set time step = %.6g\nend\n",
                  0.11 * t_c);
    TempDir dir;
    CHECK_NOTHROW(read_scene(dir.write("ok.prm", ok)));
    const auto m = input_error(too_large, "dem/time step");
    char       tc10[32];
    std::snprintf(tc10, sizeof tc10, "%.3g", t_c / 10);
    CHECK(contains(m, tc10));
    CHECK(contains(m, "t_c/50"));
    input_error("subsection contact\n  set normal damping = 1\nend\n",
                "contact/normal damping");
  }
  SECTION("particles/initial file must be readable")
  {
    input_error(
      "subsection particles\n  set initial file = /nonexistent/dump.lammps\nend\n",
      "particles/initial file");
    TempDir           dir;
    const std::string dump = dir.write("dump.lammps", "ITEM: TIMESTEP\n0\n");
    const Scene       s =
      read_scene(dir.write("ok.prm",
                           "subsection particles\n set initial file = " + dump +
                             "\nend\n"));
    CHECK(s.particles.initial_file == dump);
  }
  SECTION("malformed lines name the line and the entry")
  {
    auto m = input_error("subsection dem\n\n  set time step 1e-5\nend\n",
                         "dem/time step");
    CHECK(contains(m, ":3:"));
    CHECK(contains(m, "set NAME = VALUE"));
    m = input_error("subsection dem\n  time step = 1e-5\nend\n", "dem");
    CHECK(contains(m, ":2:"));
    m = input_error("subsection dem\n  set time step = 1e-5\n", "dem");
    CHECK(contains(m, "not closed"));
    input_error("end\n", "");
  }
  SECTION("unreadable scene file and bad --set")
  {
    try
      {
        read_scene("/nonexistent/scene.prm", {});
        FAIL("no InputError");
      }
    catch (const InputError &e)
      {
        CHECK(contains(e.what(), "/nonexistent/scene.prm"));
      }
    auto m = input_error("", "dem/time step", {"dem/time step"});
    CHECK(contains(m, "PATH=VALUE"));
    m = input_error("", "dem/time stp", {"dem/time stp=1e-5"});
    CHECK(m.rfind("--set", 0) == 0);
    input_error("", "dem/time step", {"dem/time step=-1"});
  }
}
