// The transient the evolution law is fitted to: a fields file's /transient
// group, or its /windows reduced to one series over the band bins.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "calibration/calibrate.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"

namespace shearband::calibration
{
  namespace
  {
    // The DEM's time windows (/windows, per bin) reduced to one series: the
    // mean over the band bins (0.2 < omega/Omega < 0.8 in the whole-interval
    // fields, two diameters from the walls, below H - 2 d) of the anisotropy
    // and the strain rate per window, the anisotropy's standard error from the
    // spread over those bins.
    TransientInput
    transient_from_windows(const FieldsData &d, const std::string &path)
    {
      TransientInput    in;
      const std::size_t nw = d.window_time.size(), nb = d.r.size() * d.z.size();
      for (const char *name : {"anisotropy", "strain_rate"})
        if (!d.windows.count(name))
          throw InputError(path, std::string("/windows/") + name, "missing");
      if (!d.fields.count("omega_over_Omega"))
        throw InputError(path, "/fields/omega_over_Omega", "missing");
      const auto              &wa    = d.windows.at("anisotropy");
      const auto              &wg    = d.windows.at("strain_rate");
      const auto              &ratio = d.fields.at("omega_over_Omega");
      std::vector<std::size_t> band;
      for (std::size_t iz = 0; iz < d.z.size(); ++iz)
        for (std::size_t ir = 0; ir < d.r.size(); ++ir)
          {
            const std::size_t b = iz * d.r.size() + ir;
            if (!(ratio[b] > 0.2 && ratio[b] < 0.8))
              continue;
            if (d.r[ir] < d.R_i + 2 * d.d_mean ||
                d.r[ir] > d.R_o - 2 * d.d_mean || d.z[iz] > d.H - 2 * d.d_mean)
              continue;
            band.push_back(b);
          }
      if (band.size() < 3)
        {
          in.status =
            "the /windows have fewer than 3 band bins (0.2 < omega/Omega < 0.8); beta is not calibrated";
          return in;
        }
      for (std::size_t w = 0; w < nw; ++w)
        {
          double sa = 0, sa2 = 0, sg = 0;
          int    n = 0;
          for (std::size_t b : band)
            {
              const double a = wa[w * nb + b], g = wg[w * nb + b];
              if (!std::isfinite(a) || !std::isfinite(g))
                continue;
              sa += a;
              sa2 += a * a;
              sg += g;
              ++n;
            }
          if (n < 3)
            continue;
          const double mean = sa / n,
                       var  = std::max(0.0, (sa2 - n * mean * mean) / (n - 1));
          in.data.t.push_back(d.window_time[w]);
          in.data.gamma_dot.push_back(sg / n);
          in.data.a.push_back(mean);
          in.data.a_stderr.push_back(std::max(1e-6, std::sqrt(var / n)));
        }
      try
        {
          in.data.check();
        }
      catch (const std::invalid_argument &e)
        {
          throw InputError(path, "/windows", e.what());
        }
      in.present = in.data.size() >= 4;
      in.status  = in.present ?
                     "ok: " + std::to_string(in.data.size()) +
                      " windows of the DEM (/windows), mean over " +
                      std::to_string(band.size()) + " band bins" :
                     "fewer than 4 usable /windows; beta is not calibrated";
      return in;
    }
  } // namespace

  TransientInput
  read_transient(const std::string &path)
  {
    TransientInput in;
    Hdf5File       f(path, Hdf5File::Mode::read);
    if (!f.exists("/transient") && f.exists("/windows/time"))
      return transient_from_windows(read_fields(path), path);
    if (!f.exists("/transient"))
      {
        in.status =
          "missing: the fields file has neither /windows (averaging/window interval > 0 in the DEM scene) nor "
          "/transient (/transient/time, /transient/strain_rate, /transient/anisotropy), so beta is not calibrated";
        return in;
      }
    auto read = [&](const char *name) {
      const std::string p = std::string("/transient/") + name;
      if (!f.exists(p))
        return std::vector<double>{};
      return f.read_double(p);
    };
    const auto a = read("anisotropy"), se = read("anisotropy_stderr");
    if (a.empty())
      throw InputError(path,
                       "/transient/anisotropy",
                       "missing (the windows' mean anisotropy)");
    const auto strain = read("strain");
    if (!strain.empty())
      {
        in.data = TransientData::from_strain(strain, a, se);
      }
    else
      {
        in.data.t         = read("time");
        in.data.gamma_dot = read("strain_rate");
        in.data.a         = a;
        in.data.a_stderr  = se;
        if (in.data.t.empty() || in.data.gamma_dot.empty())
          throw InputError(
            path,
            "/transient/time",
            "the windows need /transient/strain, or /transient/time and "
            "/transient/strain_rate");
      }
    try
      {
        in.data.check();
      }
    catch (const std::invalid_argument &e)
      {
        throw InputError(path, "/transient", e.what());
      }
    in.present = true;
    in.status  = "ok: " + std::to_string(in.data.size()) + " windows";
    return in;
  }

} // namespace shearband::calibration
