// The scene file layer: reads scene files into shearband::Scene, with the
// entries a ParameterTable declares (common/parameter_table.h; the program's
// table, every module's entries, is app/scene_parameters.h).
//
// Every entry has a stable path "SUBSECTION/ENTRY" (DESIGN.md §6), a pattern
// and a documentation text ending in its unit. Scene files are deal.II .prm
// files:
//   subsection geometry
//     set inner radius = 0.0147   # comment
//   end
// (keywords in lower or upper case, '#' comments, '\' at the end of a line
// continues it, "include FILE" reads another file) or deal.II-style .json
// files ({"geometry": {"inner radius": 0.0147}} or with {"value": ...}).
// Scene::text is written in the layout of deal.II's ParameterHandler
// (ShortPRM), so deal.II programs read our scenes and we read theirs.
//
// Any bad input throws shearband::InputError whose what() is one line naming
// the file (with the line number where known), the entry path and what is
// allowed. Nothing is written by anything here.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "common/parameter_table.h"
#include "common/scene.h"

namespace shearband
{

  // Reads FILE (.prm, or .json by extension), then applies OVERRIDES in order.
  // Each override is "PATH=VALUE" with '/' between subsections, e.g.
  // "dem/time step=1e-5" (the form of the command line's --set). Then checks
  // the scene as a whole (check_scene). On success:
  //   Scene::file = FILE as given, Scene::name = its stem ("inputs/a.prm" ->
  //   "a"), Scene::text = every parameter in .prm form as finally in force
  //   (re-readable by read_scene_from_string / read_scene).
  // Values keep their "0 = automatic" meaning (dem/time step 0 = t_c/50,
  // contact/tangential stiffness 0 = 2/7 k_n, ...): nothing is resolved here.
  Scene
  read_scene(const ParameterTable           &table,
             const std::string              &file,
             const std::vector<std::string> &overrides = {});

  // The same from text in memory (e.g. the `scene` attribute of a fields.h5).
  // FILE is used for messages and for Scene::file / Scene::name only; "include"
  // lines are resolved relative to the working directory.
  Scene
  read_scene_from_string(const ParameterTable           &table,
                         const std::string              &text,
                         const std::string              &file,
                         const std::vector<std::string> &overrides = {});

  // Each value against its pattern, then the table's checks (R_i < R_s < R_o,
  // the time step against the contact duration, a readable initial file, ...),
  // for a Scene built in code. FILE names the source in messages (default:
  // scene.file). read_scene calls this itself.
  void
  check_scene(const ParameterTable &table,
              const Scene          &scene,
              const std::string    &file = "");

  // Every parameter, grouped by subsection, in .prm form: documentation with
  // its unit, the allowed values (pattern/range), the default; with CURRENT
  // given, the values are CURRENT's and a value that differs from the default
  // says so. The output is itself a valid scene file.
  void
  print_parameters(const ParameterTable &table,
                   std::ostream         &out,
                   const Scene          *current = nullptr);

  // All parameters of SCENE as a compact .prm text (what Scene::text holds).
  std::string
  scene_to_prm(const ParameterTable &table, const Scene &scene);

  // The declared parameter paths, in declaration order ("geometry/type", ...).
  std::vector<std::string>
  parameter_paths(const ParameterTable &table);

  // Each parameter as declared: its path, documentation, the values allowed and
  // the default.
  struct ParameterInfo
  {
    std::string path, doc, allowed, default_value;
  };
  std::vector<ParameterInfo>
  parameter_info(const ParameterTable &table);

  // The value of one parameter of SCENE as it would be written in a .prm file;
  // throws InputError for an unknown path.
  std::string
  parameter_value(const ParameterTable &table,
                  const Scene          &scene,
                  const std::string    &path);

} // namespace shearband
