#include "compare/stage_values.h"

#include <ctime>

#include "common/parameters.h"

namespace shearband::pipeline
{

  // "path = value" lines of the scene's entries under PREFIXES (or, with
  // EXCLUDE, of all the others): what one stage depends on, for its hash.
  std::string
  scene_values(const ParameterTable           &table,
               const Scene                    &scene,
               const std::vector<std::string> &prefixes,
               bool                            exclude)
  {
    std::string text;
    for (const auto &path : parameter_paths(table))
      {
        bool match = false;
        for (const auto &prefix : prefixes)
          match = match || path.rfind(prefix, 0) == 0;
        if (match != exclude)
          text += path + " = " + parameter_value(table, scene, path) + "\n";
      }
    return text;
  }

  // The DEM (and its online averaging) does not read the calibration,
  // continuum or output entries: changing those must not redo a DEM run.
  std::string
  dem_values(const ParameterTable &table, const Scene &scene)
  {
    return scene_values(table,
                        scene,
                        {"calibration/", "continuum/", "output/"},
                        true);
  }

  std::string
  now_utc()
  {
    const std::time_t t = std::time(nullptr);
    char              b[32];
    std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
    return b;
  }

} // namespace shearband::pipeline
