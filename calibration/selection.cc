#include "calibration/selection.h"

#include <algorithm>
#include <sstream>

#include "common/errors.h"

namespace shearband::calibration
{

  namespace
  {
    const char *const reasons[] = {"no_data",
                                   "near_wall",
                                   "near_surface",
                                   "few_samples",
                                   "low_pressure"};
  }

  std::string
  Selection::report() const
  {
    std::ostringstream s;
    s << "used " << bins.size() << " of " << total << " bins; left out:";
    for (const char *r : reasons)
      s << " " << r << " " << rejected.at(r);
    s << " (wall distance " << options.wall_distance << " d, surface distance "
      << options.surface_distance << " d, samples >= " << options.min_samples
      << ", p >= " << pressure_floor << " Pa)";
    return s.str();
  }

  Selection
  select_bins(const FieldsData       &f,
              const SelectionOptions &o,
              const std::string      &file)
  {
    for (const char *name : {"strain_rate", "pressure", "mu", "anisotropy"})
      if (!f.fields.count(name))
        throw InputError(
          file,
          std::string("/fields/") + name,
          "missing: the calibration needs strain_rate, pressure, mu and anisotropy (n_z x n_r)");
    if (!(f.d_mean > 0))
      throw InputError(file,
                       "d_mean",
                       "the mean particle diameter must be > 0");
    if (f.coordinates != "rz" && f.coordinates != "xz")
      throw InputError(file,
                       "coordinates",
                       "'" + f.coordinates +
                         "' is not allowed; allowed: rz, xz");
    if (!(f.H > 0))
      throw InputError(file, "H", "the fill height must be > 0");
    const bool rz = f.coordinates == "rz";
    if (rz && !(f.R_o > f.R_i))
      throw InputError(file, "R_o", "must be > R_i");
    const std::size_t nr = f.n_r(), nz = f.n_z();
    auto field = [&](const char *name) -> const std::vector<double> * {
      const auto it = f.fields.find(name);
      return it == f.fields.end() ? nullptr : &it->second;
    };
    const auto &gd = *field("strain_rate"), &p = *field("pressure"),
               &mu = *field("mu"), &a = *field("anisotropy");
    const auto *samples = field("samples"), *mu_se = field("mu_stderr"),
               *a_se = field("anisotropy_stderr");
    const auto *s_rz = field("sigma_rz"), *s_rphi = field("sigma_rphi"),
               *s_phiz  = field("sigma_phiz"),
               *s_rz_se = field("sigma_rz_stderr");
    const auto *s_max = field("sigma_max"), *s_min = field("sigma_min");

    Selection sel;
    sel.options = o;
    sel.total   = nr * nz;
    for (const char *r : reasons)
      sel.rejected[r] = 0;
    const double     d = f.d_mean;
    std::vector<Bin> candidates;
    for (std::size_t iz = 0; iz < nz; ++iz)
      for (std::size_t ir = 0; ir < nr; ++ir)
        {
          const std::size_t b = iz * nr + ir;
          const double      r = f.r[ir], z = f.z[iz];
          if (!std::isfinite(gd[b]) || !std::isfinite(p[b]) ||
              !std::isfinite(mu[b]) || !std::isfinite(a[b]) || !(p[b] > 0) ||
              gd[b] < 0)
            {
              ++sel.rejected["no_data"];
              continue;
            }
          const double wall = rz ? std::min({r - f.R_i, f.R_o - r, z}) : z;
          if (wall < o.wall_distance * d)
            {
              ++sel.rejected["near_wall"];
              continue;
            }
          if (f.H - z < o.surface_distance * d)
            {
              ++sel.rejected["near_surface"];
              continue;
            }
          if (samples && !((*samples)[b] >= o.min_samples))
            {
              ++sel.rejected["few_samples"];
              continue;
            }
          Bin bin;
          bin.iz        = iz;
          bin.ir        = ir;
          bin.r         = r;
          bin.z         = z;
          bin.gamma_dot = gd[b];
          bin.p         = p[b];
          bin.mu        = mu[b];
          bin.a         = a[b];
          bin.I = f.rho_p > 0 ? gd[b] * d / std::sqrt(p[b] / f.rho_p) : NAN;
          if (mu_se)
            bin.mu_stderr = (*mu_se)[b];
          if (a_se)
            bin.a_stderr = (*a_se)[b];
          if (s_rz && s_rphi && s_phiz)
            {
              bin.sigma_rz = (*s_rz)[b];
              bin.tau      = std::hypot((*s_rphi)[b], (*s_phiz)[b]);
            }
          if (s_rz_se)
            bin.sigma_rz_stderr = (*s_rz_se)[b];
          if (s_max && s_min)
            bin.a_mohr = ((*s_max)[b] - (*s_min)[b]) / (2 * p[b]);
          candidates.push_back(bin);
        }
    double pmax = 0;
    for (const auto &b : candidates)
      pmax = std::max(pmax, b.p);
    sel.pressure_floor = std::isnan(o.pressure_floor) ?
                           o.relative_pressure_floor * pmax :
                           o.pressure_floor;
    for (const auto &b : candidates)
      {
        if (b.p < sel.pressure_floor)
          {
            ++sel.rejected["low_pressure"];
            continue;
          }
        sel.bins.push_back(b);
      }
    sel.mu_stderr = mu_se && !sel.bins.empty();
    sel.a_stderr  = a_se && !sel.bins.empty();
    for (const auto &b : sel.bins)
      {
        sel.mu_stderr =
          sel.mu_stderr && b.mu_stderr > 0 && std::isfinite(b.mu_stderr);
        sel.a_stderr =
          sel.a_stderr && b.a_stderr > 0 && std::isfinite(b.a_stderr);
      }
    return sel;
  }

} // namespace shearband::calibration
