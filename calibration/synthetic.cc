#include "calibration/synthetic.h"

#include <hdf5.h>

#include <cmath>
#include <random>

#include "common/errors.h"

namespace shearband::calibration {

FieldsData synthetic_fields(const law::Law& law, const SyntheticOptions& o) {
  FieldsData d;
  const double dr = (o.R_o - o.R_i) / o.n_r, dz = 1.2 * o.H / o.n_z;
  for (std::size_t i = 0; i < o.n_r; ++i) d.r.push_back(o.R_i + (i + 0.5) * dr);
  for (std::size_t k = 0; k < o.n_z; ++k) d.z.push_back((k + 0.5) * dz);
  d.R_i = o.R_i;
  d.R_s = o.R_s;
  d.R_o = o.R_o;
  d.H = o.H;
  d.Omega = o.Omega;
  d.d_mean = o.d_mean;
  d.rho_p = o.rho_p;
  d.geometry = "split_bottom";
  d.coordinates = "rz";
  d.source = "shearband calibration synthetic fields (seed " + std::to_string(o.seed) + ")";
  auto &gd = d.add("strain_rate"), &p = d.add("pressure"), &mu = d.add("mu"), &a = d.add("anisotropy");
  auto &samples = d.add("samples"), &I = d.add("inertial_number");
  std::vector<double>* mu_se = o.mu_stderr ? &d.add("mu_stderr") : nullptr;

  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::exponential_distribution<double> exponential(1.0);
  const double lg = std::log(o.gamma_dot_min), lG = std::log(o.gamma_dot_max);
  for (std::size_t k = 0; k < o.n_z; ++k)
    for (std::size_t i = 0; i < o.n_r; ++i) {
      const std::size_t b = k * o.n_r + i;
      samples[b] = d.z[k] < o.H ? 1000 : 0;
      if (!(d.z[k] < o.H)) continue;  // above the free surface: no data
      gd[b] = std::exp(lg + (lG - lg) * uniform(rng));
      p[b] = o.p_bottom + (o.p_top - o.p_bottom) * d.z[k] / o.H;
      mu[b] = law::evaluate(law, gd[b], p[b]).mu + o.mu_noise * normal(rng);
      if (mu_se) (*mu_se)[b] = o.mu_noise;
      const double a_lb = o.a_max * (1 - std::exp(-std::pow(gd[b] / o.a_gamma_dot_0, o.a_alpha)));
      a[b] = a_lb * (1 + o.a_scatter * exponential(rng));
      I[b] = gd[b] * o.d_mean / std::sqrt(p[b] / o.rho_p);
    }
  return d;
}

void append_transient(const std::string& path, const TransientData& w) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (file < 0) throw RunError("append_transient: cannot open " + path);
  const hid_t group = H5Gcreate2(file, "/transient", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  bool ok = group >= 0;
  auto write = [&](const char* name, const std::vector<double>& v) {
    if (!ok || v.empty()) return;
    const hsize_t n = v.size();
    const hid_t space = H5Screate_simple(1, &n, nullptr);
    const hid_t set = H5Dcreate2(group, name, H5T_NATIVE_DOUBLE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ok = set >= 0 && H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()) >= 0;
    if (set >= 0) H5Dclose(set);
    H5Sclose(space);
  };
  write("time", w.t);
  write("strain_rate", w.gamma_dot);
  write("anisotropy", w.a);
  write("anisotropy_stderr", w.a_stderr);
  if (group >= 0) H5Gclose(group);
  H5Fclose(file);
  if (!ok) throw RunError("append_transient: cannot write /transient to " + path);
}

}  // namespace shearband::calibration
