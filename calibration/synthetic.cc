#include "calibration/synthetic.h"

#include <hdf5.h>

#include <cmath>
#include <random>
#include <stdexcept>

#include "common/errors.h"

namespace shearband::calibration
{

  FieldsData
  synthetic_fields(const law::Law &law, const SyntheticOptions &o)
  {
    FieldsData   d;
    const double dr = (o.R_o - o.R_i) / o.n_r, dz = 1.2 * o.H / o.n_z;
    for (std::size_t i = 0; i < o.n_r; ++i)
      d.r.push_back(o.R_i + (i + 0.5) * dr);
    for (std::size_t k = 0; k < o.n_z; ++k)
      d.z.push_back((k + 0.5) * dz);
    d.R_i         = o.R_i;
    d.R_s         = o.R_s;
    d.R_o         = o.R_o;
    d.H           = o.H;
    d.Omega       = o.Omega;
    d.d_mean      = o.d_mean;
    d.rho_p       = o.rho_p;
    d.geometry    = "split_bottom";
    d.coordinates = "rz";
    d.source      = "shearband calibration synthetic fields (seed " +
               std::to_string(o.seed) + ")";
    auto &gd = d.add("strain_rate"), &p = d.add("pressure"), &mu = d.add("mu"),
         &a       = d.add("anisotropy");
    auto &samples = d.add("samples"), &I = d.add("inertial_number");
    std::vector<double> *mu_se = o.mu_stderr ? &d.add("mu_stderr") : nullptr;

    std::mt19937_64                        rng(o.seed);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    std::normal_distribution<double>       normal(0.0, 1.0);
    std::exponential_distribution<double>  exponential(1.0);
    const double lg = std::log(o.gamma_dot_min), lG = std::log(o.gamma_dot_max);
    for (std::size_t k = 0; k < o.n_z; ++k)
      for (std::size_t i = 0; i < o.n_r; ++i)
        {
          const std::size_t b = k * o.n_r + i;
          samples[b]          = d.z[k] < o.H ? 1000 : 0;
          if (!(d.z[k] < o.H))
            continue; // above the free surface: no data
          gd[b] = std::exp(lg + (lG - lg) * uniform(rng));
          p[b]  = o.p_bottom + (o.p_top - o.p_bottom) * d.z[k] / o.H;
          mu[b] = law::evaluate(law, gd[b], p[b]).mu + o.mu_noise * normal(rng);
          if (mu_se)
            (*mu_se)[b] = o.mu_noise;
          const double a_lb =
            o.a_max *
            (1 - std::exp(-std::pow(gd[b] / o.a_gamma_dot_0, o.a_alpha)));
          a[b] = a_lb * (1 + o.a_scatter * exponential(rng));
          I[b] = gd[b] * o.d_mean / std::sqrt(p[b] / o.rho_p);
        }
    return d;
  }

  double
  nonlocal_mu(const law::NonlocalFluidity &l,
              double                       g,
              double                       laplacian,
              double                       p)
  {
    const double q     = l.A * l.A * l.d * l.d * laplacian,
                 g_max = std::sqrt(p / l.rho_p) / (l.b * l.d);
    if (!(g < g_max))
      throw std::invalid_argument(
        "nonlocal_mu: g >= sqrt(p / rho_p) / (b d): no mu has g_loc(mu) = g");
    const auto h = [&](double mu) {
      return (mu - l.mu_s) * (g - l.g_loc(mu, p).value) - q;
    };
    const auto bisect = [&](double lo, double hi) { // h(lo) > 0 >= h(hi)
      for (int k = 0; k < 200 && hi - lo > 1e-15 * hi; ++k)
        {
          const double mid       = 0.5 * (lo + hi);
          (h(mid) > 0 ? lo : hi) = mid;
        }
      return 0.5 * (lo + hi);
    };
    const double mu_local =
      l.mu_s / (1 - g / g_max); // g_loc(mu_local) = g: h = -q there
    if (q < 0)
      {
        double hi = 2 * mu_local;
        while (h(hi) > 0)
          hi *= 2;
        return bisect(mu_local, hi);
      }
    const double mu_peak = l.mu_s / std::sqrt(1 - g / g_max); // dh/dmu = 0
    if (h(mu_peak) >= 0)
      return bisect(mu_peak, mu_local);
    const double creeping = l.mu_s - q / g;
    if (!(creeping > 0))
      throw std::invalid_argument(
        "nonlocal_mu: the creeping root mu_s - A^2 d^2 lap g / g is not > 0");
    return creeping;
  }

  FieldsData
  synthetic_nonlocal_fields(const law::NonlocalFluidity &law,
                            const SyntheticOptions      &o,
                            const NonlocalBand          &band)
  {
    law::NonlocalFluidity l = law;
    l.d                     = o.d_mean;
    l.rho_p                 = o.rho_p;
    SyntheticOptions grid   = o;
    grid.mu_noise           = 0;
    FieldsData d =
      synthetic_fields(law::RateIndependent{},
                       grid); // the grid, the attributes, p, samples
    d.source =
      "shearband calibration synthetic nonlocal fluidity fields (seed " +
      std::to_string(o.seed) + ")";
    auto &gd = d.fields.at("strain_rate"), &p = d.fields.at("pressure"),
         &mu = d.fields.at("mu");
    auto &a = d.fields.at("anisotropy"), &I = d.fields.at("inertial_number");
    std::vector<double> *mu_se =
      o.mu_stderr ? &d.fields.at("mu_stderr") : nullptr;
    std::mt19937_64                  rng(o.seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    const double                     w = band.width, s = band.slope;
    for (std::size_t k = 0; k < o.n_z; ++k)
      for (std::size_t i = 0; i < o.n_r; ++i)
        {
          const std::size_t b = k * o.n_r + i;
          if (!std::isfinite(p[b]))
            continue; // above the free surface
          const double r = d.r[i], u = (r - (o.R_s - s * d.z[k])) / w,
                       G = std::exp(-u * u);
          const double g = band.g_0 * (band.floor + G);
          const double laplacian =
            band.g_0 * G *
            ((4 * u * u - 2) * (1 + s * s) / (w * w) - 2 * u / (w * r));
          const double m = nonlocal_mu(l, g, laplacian, p[b]);
          gd[b]          = g * m;
          mu[b]          = m + o.mu_noise * normal(rng);
          a[b]           = mu[b];
          if (mu_se)
            (*mu_se)[b] = o.mu_noise;
          I[b] = gd[b] * o.d_mean / std::sqrt(p[b] / o.rho_p);
        }
    return d;
  }

  void
  append_transient(const std::string &path, const TransientData &w)
  {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    if (file < 0)
      throw RunError("append_transient: cannot open " + path);
    const hid_t group =
      H5Gcreate2(file, "/transient", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    bool ok    = group >= 0;
    auto write = [&](const char *name, const std::vector<double> &v) {
      if (!ok || v.empty())
        return;
      const hsize_t n     = v.size();
      const hid_t   space = H5Screate_simple(1, &n, nullptr);
      const hid_t   set   = H5Dcreate2(group,
                                   name,
                                   H5T_NATIVE_DOUBLE,
                                   space,
                                   H5P_DEFAULT,
                                   H5P_DEFAULT,
                                   H5P_DEFAULT);
      ok                  = set >= 0 && H5Dwrite(set,
                                H5T_NATIVE_DOUBLE,
                                H5S_ALL,
                                H5S_ALL,
                                H5P_DEFAULT,
                                v.data()) >= 0;
      if (set >= 0)
        H5Dclose(set);
      H5Sclose(space);
    };
    write("time", w.t);
    write("strain_rate", w.gamma_dot);
    write("anisotropy", w.a);
    write("anisotropy_stderr", w.a_stderr);
    if (group >= 0)
      H5Gclose(group);
    H5Fclose(file);
    if (!ok)
      throw RunError("append_transient: cannot write /transient to " + path);
  }

} // namespace shearband::calibration
