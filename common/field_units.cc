#include "common/field_units.h"

#include <map>

#include "common/errors.h"

namespace shearband
{

  namespace
  {

    bool
    starts_with(const std::string &s, const std::string &prefix)
    {
      return s.compare(0, prefix.size(), prefix) == 0;
    }

    const std::string stderr_suffix = "_stderr";

    std::string
    base_name(const std::string &name)
    {
      if (name.size() > stderr_suffix.size() &&
          name.compare(name.size() - stderr_suffix.size(),
                       stderr_suffix.size(),
                       stderr_suffix) == 0)
        return name.substr(0, name.size() - stderr_suffix.size());
      return name;
    }

  } // namespace

  std::string
  field_units(const std::string &name)
  {
    static const std::map<std::string, std::string> units = {
      {"volume_fraction", "1"},
      {"density", "kg/m^3"},
      {"samples", "1"},
      {"coordination", "1"},
      {"omega", "1/s"},
      {"omega_over_Omega", "1"},
      {"d1", "1/s"},
      {"d2", "1/s"},
      {"strain_rate", "1/s"},
      {"theta", "rad"},
      {"pressure", "Pa"},
      {"shear_stress", "Pa"},
      {"deviator", "Pa"},
      {"anisotropy", "1"},
      {"mu", "1"},
      {"inertial_number", "1"},
      {"coaxiality", "1"},
      {"principal_misalignment", "deg"},
      {"neutral_misalignment", "deg"},
      {"fluidity", "1/s"},
      {"viscosity", "Pa s"},
      {"fabric_anisotropy", "1"},
    };
    // Families: velocity components, stress components and eigenvalues, unit
    // eigenvector components, fabric tensor components.
    static const std::pair<const char *, const char *> families[] = {
      {"v_", "m/s"}, {"sigma_", "Pa"}, {"e_", "1"}, {"fabric_", "1"}};
    const std::string base = base_name(name);
    const auto        it   = units.find(base);
    if (it != units.end())
      return it->second;
    for (const auto &[prefix, unit] : families)
      if (starts_with(base, prefix))
        return unit;
    throw RunError("field '" + name +
                   "' has no declared unit (common/field_units.cc)");
  }

  std::string
  band_units(const std::string &name)
  {
    const std::string base = base_name(name);
    if (base == "z" || base == "R_c" || base == "W")
      return "m";
    if (base == "residual")
      return "1";
    throw RunError("band dataset '" + name +
                   "' has no declared unit (common/field_units.cc)");
  }

} // namespace shearband
