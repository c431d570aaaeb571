// Which bins of fields.h5 the calibration uses (DESIGN.md §4): bins away from
// the walls and the free surface, with enough samples, the pressure above a
// floor and finite values. Each rejected bin is counted under the first reason
// it fails, in this order:
//   no_data        strain_rate, pressure, mu or anisotropy not finite (or p <=
//   0) near_wall      bin centre closer than wall_distance particle diameters
//   to a wall:
//                  rz: the inner cylinder r = R_i, the outer cylinder r = R_o,
//                  the bottom z = 0; xz: the bottom z = 0 (x is periodic)
//   near_surface   closer than surface_distance diameters below the free
//   surface z = H few_samples    `samples` (particle-snapshots in the bin)
//   below min_samples low_pressure   p below the pressure floor (default: 1 %
//   of the largest p of the
//                  bins that passed the other tests)
#pragma once

#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "common/fields_file.h"

namespace shearband::calibration
{

  struct SelectionOptions
  {
    double wall_distance    = 2.0; // particle diameters (d_mean)
    double surface_distance = 2.0; // particle diameters below z = H
    double min_samples      = 20;  // particle-snapshots per bin
    double pressure_floor =
      NAN; // Pa; NaN: relative_pressure_floor x the largest p
    double relative_pressure_floor = 0.01;
  };

  struct Bin
  {
    std::size_t iz = 0, ir = 0;
    double      r = 0, z = 0, gamma_dot = 0, p = 0, mu = 0, a = 0, I = 0;
    double      mu_stderr = NAN, a_stderr = NAN;
    // For the sigma_rz claim (NaN when not in the file): sigma_rz, its
    // standard error, and |tau| = sqrt(sigma_rphi^2 + sigma_phiz^2).
    double sigma_rz = NAN, sigma_rz_stderr = NAN, tau = NAN;
    // The anisotropy with sigma_D read as the Mohr-circle radius, (sigma_max -
    // sigma_min) / 2p, beside ours (a = sqrt(J_2) / p): claim 2 under both.
    double a_mohr = NAN;
  };

  struct Selection
  {
    std::vector<Bin> bins;
    std::size_t      total = 0; // bins in the file
    std::map<std::string, std::size_t>
                     rejected; // reason -> count (every reason listed)
    double           pressure_floor = 0; // the floor applied [Pa]
    bool             mu_stderr = false;  // every selected bin has mu_stderr > 0
    bool             a_stderr  = false;
    SelectionOptions options;
    std::string
    report()
      const; // "used 312 of 600 bins; left out: no_data 40, near_wall 120, ..."
  };

  // FILE names the fields file in errors. Missing datasets (strain_rate,
  // pressure, mu, anisotropy) or a d_mean <= 0 are an InputError naming
  // /fields/NAME or the attribute.
  Selection
  select_bins(const FieldsData       &fields,
              const SelectionOptions &options,
              const std::string      &file);

} // namespace shearband::calibration
