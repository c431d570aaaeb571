#include "common/fields_file.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "common/atomic_file.h"
#include "common/band_fit.h"
#include "common/code_version.h"
#include "common/errors.h"
#include "common/field_units.h"
#include "common/hdf5_file.h"
#include "common/scene.h"
#include "common/xdmf.h"

namespace shearband
{

  std::vector<double> &
  FieldsData::add(const std::string &name)
  {
    auto &v = fields[name];
    v.assign(r.size() * z.size(), NAN);
    return v;
  }

  void
  averaging_grid(const Scene         &scene,
                 std::vector<double> &first,
                 std::vector<double> &z)
  {
    const auto  &g     = scene.geometry;
    const bool   box   = g.type == GeometryType::box;
    const double start = box ? 0.0 : g.inner_radius,
                 span  = box ? g.box_lx : g.outer_radius - g.inner_radius;
    const int    n = std::max(1, int(std::lround(span / scene.averaging.dr)));
    const double h = span / n, dz = scene.averaging.dz;
    const int    n_z = std::max(1, int(std::ceil(1.3 * g.fill_height / dz)));
    first.clear();
    z.clear();
    for (int k = 0; k < n; ++k)
      first.push_back(start + (k + 0.5) * h);
    for (int k = 0; k < n_z; ++k)
      z.push_back((k + 0.5) * dz);
  }

  void
  FieldsData::fit_bands()
  {
    band_z               = z;
    const std::size_t nz = z.size();
    for (auto *v :
         {&band_R_c, &band_W, &band_R_c_stderr, &band_W_stderr, &band_residual})
      v->assign(nz, NAN);
    const auto &ratio = fields.at("omega_over_Omega");
    const auto  se    = fields.find("omega_over_Omega_stderr");
    for (std::size_t iz = 0; iz < nz; ++iz)
      {
        std::vector<double> y(ratio.begin() + iz * r.size(),
                              ratio.begin() + (iz + 1) * r.size());
        std::vector<double> sigma;
        if (se != fields.end())
          {
            sigma.assign(se->second.begin() + iz * r.size(),
                         se->second.begin() + (iz + 1) * r.size());
            bool usable = true; // weights only if every point with data has a
                                // positive error
            for (std::size_t k = 0; k < y.size(); ++k)
              usable &= !std::isfinite(y[k]) || (sigma[k] > 0);
            if (!usable)
              sigma.clear();
          }
        const BandFit fit = fit_band(r, y, sigma);
        if (!fit.ok)
          continue;
        band_R_c[iz]        = fit.R_c;
        band_W[iz]          = fit.W;
        band_R_c_stderr[iz] = fit.R_c_stderr;
        band_W_stderr[iz]   = fit.W_stderr;
        band_residual[iz]   = fit.rms_residual;
      }
  }

  void
  write_fields(const std::string &path, const FieldsData &d)
  {
    // A field without a declared unit is refused before a file is created.
    for (const auto &entry : d.fields)
      field_units(entry.first);
    for (const auto &entry : d.windows)
      field_units(entry.first);
    const std::string tmp = temporary_path(path);
    {
      Hdf5File f(tmp, Hdf5File::Mode::truncate);
      // Every dataset carries its SI unit (h5py: dataset.attrs["units"]).
      auto with_units = [&f](const std::string &path,
                             const std::string &units) {
        f.write_attribute_on(path, "units", units);
      };
      f.write("/grid/r", d.r);
      f.write("/grid/z", d.z);
      with_units("/grid/r", "m");
      with_units("/grid/z", "m");
      for (const auto &[name, v] : d.fields)
        {
          f.write("/fields/" + name, v, {d.z.size(), d.r.size()});
          with_units("/fields/" + name, field_units(name));
        }
      if (!d.band_z.empty())
        {
          const std::pair<const char *, const std::vector<double> *> band[] = {
            {"z", &d.band_z},
            {"R_c", &d.band_R_c},
            {"W", &d.band_W},
            {"R_c_stderr", &d.band_R_c_stderr},
            {"W_stderr", &d.band_W_stderr},
            {"residual", &d.band_residual}};
          for (const auto &[name, v] : band)
            {
              f.write(std::string("/band/") + name, *v);
              with_units(std::string("/band/") + name, band_units(name));
            }
        }
      if (!d.window_time.empty())
        {
          f.write("/windows/time", d.window_time);
          with_units("/windows/time", "s");
          for (const auto &[name, v] : d.windows)
            {
              f.write("/windows/" + name,
                      v,
                      {d.window_time.size(), d.z.size(), d.r.size()});
              with_units("/windows/" + name, field_units(name));
            }
        }
      f.write_attribute("R_i", d.R_i);
      f.write_attribute("R_s", d.R_s);
      f.write_attribute("R_o", d.R_o);
      f.write_attribute("H", d.H);
      f.write_attribute("Omega", d.Omega);
      f.write_attribute("d_mean", d.d_mean);
      f.write_attribute("rho_p", d.rho_p);
      f.write_attribute("geometry", d.geometry);
      f.write_attribute("coordinates", d.coordinates);
      f.write_attribute("source", d.source);
      f.write_attribute("scene", d.scene);
      f.write_attribute("code",
                        code_identity()); // the code that wrote this file
      for (const auto &[name, value] : d.numbers)
        f.write_attribute(name, value);
    }
    commit_temporary(path);
    // ParaView's view of the file: X.h5 -> X.xmf beside it.
    const std::filesystem::path h5(path);
    std::filesystem::path       xmf = h5;
    xmf.replace_extension(".xmf");
    write_xdmf(xmf.string(),
               {{h5.stem().string(), h5.filename().string(), &d}});
  }

  FieldsData
  read_fields(const std::string &path)
  {
    Hdf5File   f(path, Hdf5File::Mode::read);
    FieldsData d;
    d.r = f.read_double("/grid/r");
    d.z = f.read_double("/grid/z");
    for (const auto *axis : {&d.r, &d.z})
      {
        const char *name = axis == &d.r ? "/grid/r" : "/grid/z";
        if (axis->empty())
          throw InputError(path, "", std::string(name) + " is empty");
        for (std::size_t k = 0; k < axis->size(); ++k)
          if (!std::isfinite((*axis)[k]) ||
              (k > 0 && !((*axis)[k] > (*axis)[k - 1])))
            throw InputError(path,
                             "",
                             std::string(name) +
                               " is not finite and increasing (entry " +
                               std::to_string(k) + ")");
      }
    d.R_i         = f.read_attribute_double("R_i");
    d.R_s         = f.read_attribute_double("R_s");
    d.R_o         = f.read_attribute_double("R_o");
    d.H           = f.read_attribute_double("H");
    d.Omega       = f.read_attribute_double("Omega");
    d.d_mean      = f.read_attribute_double("d_mean");
    d.rho_p       = f.read_attribute_double("rho_p");
    d.geometry    = f.read_attribute_string("geometry");
    d.coordinates = f.read_attribute_string("coordinates");
    // Where the file came from and its scene: optional (another tool may not
    // know them).
    if (f.has_attribute("source"))
      d.source = f.read_attribute_string("source");
    if (f.has_attribute("scene"))
      d.scene = f.read_attribute_string("scene");
    if (f.has_attribute("code"))
      d.code = f.read_attribute_string("code");
    for (const auto &name : f.numeric_attribute_names())
      if (name != "R_i" && name != "R_s" && name != "R_o" && name != "H" &&
          name != "Omega" && name != "d_mean" && name != "rho_p")
        d.numbers[name] = f.read_attribute_double(name);
    for (const auto &name : f.members("/fields"))
      {
        const auto dims = f.dims("/fields/" + name);
        if (dims != std::vector<std::uint64_t>{d.z.size(), d.r.size()})
          throw InputError(path,
                           "",
                           "/fields/" + name + " is not n_z x n_r = " +
                             std::to_string(d.z.size()) + " x " +
                             std::to_string(d.r.size()));
        d.fields[name] = f.read_double("/fields/" + name);
      }
    if (f.exists("/windows/time"))
      {
        d.window_time = f.read_double("/windows/time");
        for (const auto &name : f.members("/windows"))
          {
            if (name == "time")
              continue;
            if (f.dims("/windows/" + name) !=
                std::vector<std::uint64_t>{d.window_time.size(),
                                           d.z.size(),
                                           d.r.size()})
              throw InputError(
                path, "", "/windows/" + name + " is not n_windows x n_z x n_r");
            d.windows[name] = f.read_double("/windows/" + name);
          }
      }
    if (f.exists("/band/z"))
      {
        d.band_z   = f.read_double("/band/z");
        d.band_R_c = f.read_double("/band/R_c");
        d.band_W   = f.read_double("/band/W");
        // The errors and residuals of the band are optional.
        auto optional = [&](const std::string &name) {
          return f.exists(name) ? f.read_double(name) :
                                  std::vector<double>(d.band_z.size(), NAN);
        };
        d.band_R_c_stderr = optional("/band/R_c_stderr");
        d.band_W_stderr   = optional("/band/W_stderr");
        d.band_residual   = optional("/band/residual");
        for (const auto *v : {&d.band_R_c,
                              &d.band_W,
                              &d.band_R_c_stderr,
                              &d.band_W_stderr,
                              &d.band_residual})
          if (v->size() != d.band_z.size())
            throw InputError(
              path, "", "the /band datasets are not all of /band/z's length");
      }
    return d;
  }

} // namespace shearband
