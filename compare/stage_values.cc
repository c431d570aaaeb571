#include "compare/stage_values.h"

#include <ctime>

#include "common/parameters.h"

namespace shearband::pipeline
{

  namespace
  {
    // Entries that say how the engine runs, not what it runs: another value
    // changes a trajectory at round-off level only (threads, load balance,
    // skin, sort interval) or not at all (progress lines, checkpoints). A run
    // that differs from another only in these reuses its stages.
    bool
    engine_only(const std::string &path)
    {
      static const char *entries[] = {"dem/threads",
                                      "dem/load balance",
                                      "dem/skin",
                                      "dem/sort interval",
                                      "dem/progress interval",
                                      "dem/checkpoint interval"};
      for (const char *entry : entries)
        if (path == entry)
          return true;
      return false;
    }

    bool
    under(const std::string &path, const std::vector<std::string> &prefixes)
    {
      for (const auto &prefix : prefixes)
        if (path.rfind(prefix, 0) == 0)
          return true;
      return false;
    }

    std::string
    line(const ParameterTable &table,
         const Scene          &scene,
         const std::string    &path)
    {
      return path + " = " + parameter_value(table, scene, path) + "\n";
    }
  } // namespace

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
      if (under(path, prefixes) != exclude)
        text += line(table, scene, path);
    return text;
  }

  std::string
  model_values(const ParameterTable &table, const Scene &scene)
  {
    std::string text;
    for (const auto &path : parameter_paths(table))
      if (!engine_only(path))
        text += line(table, scene, path);
    return text;
  }

  // The DEM (and its online averaging) does not read the calibration,
  // continuum or output entries: changing those must not redo a DEM run.
  std::string
  dem_values(const ParameterTable &table, const Scene &scene)
  {
    static const std::vector<std::string> unread = {"calibration/",
                                                    "continuum/",
                                                    "output/"};
    std::string                           text;
    for (const auto &path : parameter_paths(table))
      if (!engine_only(path) && !under(path, unread))
        text += line(table, scene, path);
    return text;
  }

  std::string
  legacy_dem_values(const ParameterTable &table, const Scene &scene)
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
