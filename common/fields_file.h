// fields.h5 (DEM side) and prediction.h5 (continuum side): one layout,
// DESIGN.md §6.
//   /grid/r (n_r), /grid/z (n_z)        bin or sample centres [m]
//   /fields/NAME  n_z x n_r             NaN where there is no data; NAME_stderr
//   where known /band/{z,R_c,W,R_c_stderr,W_stderr,residual}   the erf fit per
//   height (NaN: no band) /windows/time (n_w), /windows/NAME (n_w x n_z x n_r)
//   optional: fields of successive
//                                       time windows after the shear starts
//                                       (start-up transient)
//   root attributes R_i R_s R_o H Omega d_mean rho_p geometry coordinates
//   source scene code
#pragma once

#include <map>
#include <string>
#include <vector>

namespace shearband
{

  struct Scene;

  // The averaging grid of a scene, shared by the DEM fields and the continuum
  // predictions so that they compare point by point: the first coordinate (r in
  // [R_i, R_o], or x in [0, L_x) for the box) in n = round(span / averaging/dr)
  // equal cells, z in ceil(1.3 H / averaging/dz) cells of averaging/dz (room
  // for dilation); the cell centres.
  void
  averaging_grid(const Scene         &scene,
                 std::vector<double> &first,
                 std::vector<double> &z);

  struct FieldsData
  {
    std::vector<double> r, z;
    std::map<std::string, std::vector<double>>
                        fields; // row-major: index iz * n_r + ir
    std::vector<double> band_z, band_R_c, band_W, band_R_c_stderr,
      band_W_stderr, band_residual;
    double R_i = 0, R_s = 0, R_o = 0, H = 0, Omega = 0, d_mean = 0, rho_p = 0;
    std::string geometry, coordinates, source, scene;
    std::string
      code; // the code that wrote the file (code_identity()), empty if unknown
    std::map<std::string, double>
      numbers; // further root attributes (e.g. snapshots, t_start)
    std::vector<double>
      window_time; // centre of each time window [s since the shear started]
    std::map<std::string, std::vector<double>>
      windows; // index (iw * n_z + iz) * n_r + ir

    std::size_t
    n_r() const
    {
      return r.size();
    }
    std::size_t
    n_z() const
    {
      return z.size();
    }
    double &
    at(const std::string &name, std::size_t iz, std::size_t ir)
    {
      return fields.at(name)[iz * r.size() + ir];
    }
    double
    at(const std::string &name, std::size_t iz, std::size_t ir) const
    {
      return fields.at(name)[iz * r.size() + ir];
    }
    std::vector<double> &
    add(const std::string &name); // a new n_z x n_r field, all NaN
    // The erf fit of omega_over_Omega at every height (with its stderr as
    // weights).
    void
    fit_bands();
  };

  // Written to PATH.tmp and renamed: a crash leaves no broken file.
  void
  write_fields(const std::string &path, const FieldsData &data);
  FieldsData
  read_fields(const std::string &path);

} // namespace shearband
