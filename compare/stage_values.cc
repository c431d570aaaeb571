#include "compare/stage_values.h"

#include <algorithm>
#include <ctime>

#include "common/parameters.h"

namespace shearband::pipeline
{

  namespace
  {
    bool
    under(const std::string &path, const std::vector<std::string> &prefixes)
    {
      for (const auto &prefix : prefixes)
        if (path.rfind(prefix, 0) == 0)
          return true;
      return false;
    }

    bool
    engine_only(const std::string &path)
    {
      const auto &entries = engine_only_entries();
      return std::find(entries.begin(), entries.end(), path) != entries.end();
    }

    // The DEM (and its online averaging) does not read these.
    const std::vector<std::string> unread_by_dem = {"calibration/",
                                                    "continuum/",
                                                    "output/"};

    // "path = value" lines of the entries for which KEEP(path) holds.
    template <class Keep>
    std::string
    lines_where(const ParameterTable &table, const Scene &scene, Keep keep)
    {
      std::string text;
      for (const auto &path : parameter_paths(table))
        if (keep(path))
          text += path + " = " + parameter_value(table, scene, path) + "\n";
      return text;
    }
  } // namespace

  // Entries that say how the engine runs, not what it runs: another value
  // changes a trajectory at round-off level only (threads, load balance,
  // skin, sort interval) or not at all (progress lines, checkpoints). A run
  // that differs from another only in these reuses its stages.
  const std::vector<std::string> &
  engine_only_entries()
  {
    static const std::vector<std::string> entries = {"dem/threads",
                                                     "dem/load balance",
                                                     "dem/skin",
                                                     "dem/sort interval",
                                                     "dem/progress interval",
                                                     "dem/checkpoint interval"};
    return entries;
  }

  std::string
  scene_values(const ParameterTable           &table,
               const Scene                    &scene,
               const std::vector<std::string> &prefixes,
               bool                            exclude)
  {
    return lines_where(table, scene, [&](const std::string &path) {
      return under(path, prefixes) != exclude;
    });
  }

  std::string
  model_values(const ParameterTable &table, const Scene &scene)
  {
    return lines_where(table, scene, [](const std::string &path) {
      return !engine_only(path);
    });
  }

  std::string
  dem_values(const ParameterTable &table, const Scene &scene)
  {
    return lines_where(table, scene, [](const std::string &path) {
      return !engine_only(path) && !under(path, unread_by_dem);
    });
  }

  std::string
  legacy_dem_values(const ParameterTable &table, const Scene &scene)
  {
    return lines_where(table, scene, [](const std::string &path) {
      return !under(path, unread_by_dem);
    });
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
