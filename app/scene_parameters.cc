#include "app/scene_parameters.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "averaging/parameters.h"
#include "calibration/parameters.h"
#include "continuum/parameters.h"
#include "dem/parameters.h"

namespace shearband
{
  namespace
  {

    // The pipeline's own entries (output/).
    void
    declare_output_parameters(ParameterTable &t)
    {
      t.add(text(
        "output/directory",
        SCENE_FIELD(output_directory),
        "Output directory of the run; empty = runs/<scene name>/; the command "
        "line's -o overrides it [path]",
        TextKind::text));
      t.add(text(
        "output/size study sectors",
        SCENE_FIELD(size_study_sectors),
        "shearband run: also runs the DEM of this scene at these sector angles "
        "(comma-separated, degrees; the same physics with more or fewer particles) "
        "into DIR/size/sector_ANGLE, for the report's DEM cost against the statistical "
        "error of the band; empty = none [degrees]",
        TextKind::text));
      t.add_check([](const Scene &s, const CheckFailure &fail) {
        for (const double angle : size_study_angles(s))
          if (!(angle > 0 && angle <= 360) ||
              s.geometry.type == GeometryType::box)
            fail(
              "output/size study sectors",
              quoted_value(s.size_study_sectors) +
                " is not allowed: a comma-separated list of sector angles in (0, 360] "
                "degrees, for a ring cell");
      });
    }

    ParameterTable
    make_scene_parameters()
    {
      ParameterTable t;
      dem::declare_parameters(t);
      averaging::declare_parameters(t);
      calibration::declare_parameters(t);
      continuum::declare_parameters(t);
      declare_output_parameters(t);
      return t;
    }

  } // namespace

  const ParameterTable &
  scene_parameters()
  {
    static const ParameterTable table = make_scene_parameters();
    return table;
  }

  Scene
  read_scene(const std::string &file, const std::vector<std::string> &overrides)
  {
    return read_scene(scene_parameters(), file, overrides);
  }

  Scene
  read_scene_from_string(const std::string              &text,
                         const std::string              &file,
                         const std::vector<std::string> &overrides)
  {
    return read_scene_from_string(scene_parameters(), text, file, overrides);
  }

  std::vector<double>
  size_study_angles(const Scene &scene)
  {
    std::vector<double> out;
    std::stringstream   in(scene.size_study_sectors);
    std::string         item;
    while (std::getline(in, item, ','))
      {
        const auto b = item.find_first_not_of(" \t"),
                   e = item.find_last_not_of(" \t");
        if (b == std::string::npos)
          continue;
        item             = item.substr(b, e - b + 1);
        char        *end = nullptr;
        const double v   = std::strtod(item.c_str(), &end);
        out.push_back(end && *end == '\0' ? v : NAN);
      }
    return out;
  }

} // namespace shearband
