#include "dem/averaging.h"

#include <algorithm>
#include <cmath>

#include "common/contact_law.h"
#include "common/errors.h"

namespace shearband::dem {

namespace {
enum Q { mass = 0, volume, mom_r, mom_phi, mom_z, mom_omega, count };
}

BinAverager::BinAverager(const Scene& scene) : scene_(scene) {
  const auto& g = scene.geometry;
  if (g.type == GeometryType::box)
    throw NotImplemented("averaging of the box in (x, z) is not implemented yet (issue #3)");
  if (scene.averaging.kernel != AveragingKernel::bins)
    throw NotImplemented("averaging/kernel = gaussian is not implemented yet (issue #3); use bins");
  const int n_r = std::max(1, int(std::lround((g.outer_radius - g.inner_radius) / scene.averaging.dr)));
  dr_ = (g.outer_radius - g.inner_radius) / n_r;
  r0_ = g.inner_radius;
  dz_ = scene.averaging.dz;
  const int n_z = std::max(1, int(std::ceil(1.3 * g.fill_height / dz_)));  // room for dilation
  for (int k = 0; k < n_r; ++k) r_.push_back(r0_ + (k + 0.5) * dr_);
  for (int k = 0; k < n_z; ++k) z_.push_back((k + 0.5) * dz_);
  sector_ = g.sector_angle >= 360 ? 2 * pi : g.sector_angle * pi / 180;
  omega_drive_ = 2 * pi * scene.drive.rotation_rate;
}

double BinAverager::bin_volume(std::size_t ir) const {
  const double a = r0_ + ir * dr_, b = a + dr_;
  return 0.5 * sector_ * (b * b - a * a) * dz_;
}

void BinAverager::add(const ParticleSample& s) {
  const std::size_t nr = r_.size(), nz = z_.size();
  std::vector<double> acc(quantities * nr * nz, 0.0);
  const double rho = scene_.particles.density;
  for (std::size_t i = 0; i < s.count; ++i) {
    const double r = std::hypot(s.x[i], s.y[i]);
    const long ir = long(std::floor((r - r0_) / dr_)), iz = long(std::floor(s.z[i] / dz_));
    if (ir < 0 || ir >= long(nr) || iz < 0 || iz >= long(nz)) continue;
    const double vol = 4.0 / 3.0 * pi * s.radius[i] * s.radius[i] * s.radius[i], m = rho * vol;
    const double ex = s.x[i] / r, ey = s.y[i] / r;
    const double v_r = s.vx[i] * ex + s.vy[i] * ey, v_phi = s.vy[i] * ex - s.vx[i] * ey;
    double* a = &acc[quantities * (iz * nr + ir)];
    a[mass] += m;
    a[volume] += vol;
    a[mom_r] += m * v_r;
    a[mom_phi] += m * v_phi;
    a[mom_z] += m * s.vz[i];
    a[mom_omega] += m * v_phi / r;
    a[count] += 1;
  }
  per_snapshot_.push_back(std::move(acc));
  ++snapshots_;
}

FieldsData BinAverager::finish() const {
  if (snapshots_ == 0) throw InputError("", "averaging/start time", "no snapshot at or after the start time");
  const std::size_t nr = r_.size(), nz = z_.size(), n = snapshots_;
  FieldsData d;
  d.r = r_;
  d.z = z_;
  const auto& g = scene_.geometry;
  d.R_i = g.inner_radius;
  d.R_s = g.split_radius;
  d.R_o = g.outer_radius;
  d.H = g.fill_height;
  d.Omega = omega_drive_;
  d.d_mean = 2 * scene_.particles.mean_radius;
  d.rho_p = scene_.particles.density;
  d.geometry = g.type == GeometryType::couette ? "couette" : "split_bottom";
  d.coordinates = "rz";
  d.source = "shearband dem averaging (bins)";
  d.scene = scene_.text;
  d.numbers["snapshots"] = double(n);
  d.numbers["averaging_start_time"] = scene_.averaging.start_time;

  for (const char* name : {"volume_fraction", "density", "v_r", "v_phi", "v_z", "omega", "omega_over_Omega",
                           "samples", "density_stderr", "v_phi_stderr", "omega_stderr", "omega_over_Omega_stderr",
                           "strain_rate", "d1", "d2", "theta"})
    d.add(name);
  for (std::size_t iz = 0; iz < nz; ++iz)
    for (std::size_t ir = 0; ir < nr; ++ir) {
      const std::size_t b = iz * nr + ir;
      double tot[quantities] = {};
      for (const auto& snap : per_snapshot_)
        for (int q = 0; q < quantities; ++q) tot[q] += snap[quantities * b + q];
      const double volume_bin = bin_volume(ir);
      d.fields["samples"][b] = tot[count];
      d.fields["volume_fraction"][b] = tot[volume] / (n * volume_bin);
      d.fields["density"][b] = tot[mass] / (n * volume_bin);
      if (!(tot[mass] > 0)) continue;  // no particle ever: velocities stay NaN
      d.fields["v_r"][b] = tot[mom_r] / tot[mass];
      d.fields["v_phi"][b] = tot[mom_phi] / tot[mass];
      d.fields["v_z"][b] = tot[mom_z] / tot[mass];
      const double omega = tot[mom_omega] / tot[mass];
      d.fields["omega"][b] = omega;
      d.fields["omega_over_Omega"][b] = omega_drive_ != 0 ? omega / omega_drive_ : NAN;
      if (n < 2) continue;
      // Block averages, one block per snapshot: the standard error of the mean.
      double s_rho = 0, s_rho2 = 0, s_v = 0, s_v2 = 0, s_w = 0, s_w2 = 0;
      std::size_t blocks = 0;
      for (const auto& snap : per_snapshot_) {
        const double* a = &snap[quantities * b];
        const double rho = a[mass] / volume_bin;
        s_rho += rho;
        s_rho2 += rho * rho;
        if (!(a[mass] > 0)) continue;
        const double v = a[mom_phi] / a[mass], w = a[mom_omega] / a[mass];
        s_v += v; s_v2 += v * v; s_w += w; s_w2 += w * w;
        ++blocks;
      }
      auto stderr_of = [](double s, double s2, std::size_t k) {
        if (k < 2) return double(NAN);
        const double mean = s / k, var = std::max(0.0, (s2 - k * mean * mean) / (k - 1));
        return std::sqrt(var / k);
      };
      d.fields["density_stderr"][b] = stderr_of(s_rho, s_rho2, n);
      d.fields["v_phi_stderr"][b] = stderr_of(s_v, s_v2, blocks);
      d.fields["omega_stderr"][b] = stderr_of(s_w, s_w2, blocks);
      d.fields["omega_over_Omega_stderr"][b] =
          omega_drive_ != 0 ? d.fields["omega_stderr"][b] / std::abs(omega_drive_) : NAN;
    }
  // Eq. (1) in terms of omega = v_phi / r: d1 = r/2 d(omega)/dr, d2 = r/2 d(omega)/dz
  // (the same as 1/2 (d v_phi/dr - v_phi/r) and 1/2 d v_phi/dz), by centred differences
  // (one-sided at the edges, NaN next to a bin without data).
  const auto& w = d.fields["omega"];
  auto derivative = [&](std::size_t iz, std::size_t ir, bool along_r) {
    const std::size_t n_along = along_r ? nr : nz, k = along_r ? ir : iz;
    auto value = [&](std::size_t j) { return along_r ? w[iz * nr + j] : w[j * nr + ir]; };
    const double h = along_r ? dr_ : dz_;
    if (n_along < 2) return double(NAN);
    const std::size_t lo = k == 0 ? 0 : k - 1, hi = k + 1 == n_along ? k : k + 1;
    return (value(hi) - value(lo)) / ((hi - lo) * h);  // NaN propagates
  };
  for (std::size_t iz = 0; iz < nz; ++iz)
    for (std::size_t ir = 0; ir < nr; ++ir) {
      const std::size_t b = iz * nr + ir;
      const double d1 = 0.5 * r_[ir] * derivative(iz, ir, true), d2 = 0.5 * r_[ir] * derivative(iz, ir, false);
      const double rate = std::sqrt(d1 * d1 + d2 * d2);
      d.fields["d1"][b] = d1;
      d.fields["d2"][b] = d2;
      d.fields["strain_rate"][b] = rate;
      d.fields["theta"][b] = rate > 0 ? std::acos(std::clamp(d1 / rate, -1.0, 1.0)) : NAN;
    }
  d.fit_bands();
  return d;
}

}  // namespace shearband::dem

#include <algorithm>
#include <filesystem>

#include "common/hdf5_file.h"

namespace shearband::dem {

namespace {
std::vector<std::string> snapshot_files(const std::string& dir) {
  namespace fs = std::filesystem;
  std::vector<std::string> files;
  const fs::path snaps = fs::path(dir) / "snapshots";
  std::error_code ec;
  if (fs::is_directory(snaps, ec))
    for (const auto& e : fs::directory_iterator(snaps))
      if (e.path().extension() == ".h5" && e.path().filename().string().rfind("snapshot_", 0) == 0)
        files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(dir, "", "no snapshots (snapshots/snapshot_*.h5) in this run directory");
  return files;
}
}  // namespace

std::string snapshot_scene_text(const std::string& dir) {
  return Hdf5File(snapshot_files(dir).front(), Hdf5File::Mode::read).read_attribute_string("scene");
}

FieldsData average_snapshots(const Scene& scene, const std::string& dir) {
  BinAverager avg(scene);
  for (const auto& file : snapshot_files(dir)) {
    Hdf5File f(file, Hdf5File::Mode::read);
    if (f.read_attribute_double("time") < scene.averaging.start_time - 1e-12) continue;
    const auto motion = f.read_uint8("/particles/motion");
    const auto radius = f.read_double("/particles/radius");
    const auto pos = f.read_double("/particles/position"), vel = f.read_double("/particles/velocity");
    if (pos.size() != 3 * motion.size() || vel.size() != 3 * motion.size() || radius.size() != motion.size())
      throw InputError(file, "", "particle datasets of different lengths");
    std::vector<double> x, y, z, vx, vy, vz, a;
    for (std::size_t i = 0; i < motion.size(); ++i) {
      if (motion[i] != 0) continue;  // glued wall particles are not part of the flow
      x.push_back(pos[3 * i]); y.push_back(pos[3 * i + 1]); z.push_back(pos[3 * i + 2]);
      vx.push_back(vel[3 * i]); vy.push_back(vel[3 * i + 1]); vz.push_back(vel[3 * i + 2]);
      a.push_back(radius[i]);
    }
    avg.add({x.data(), y.data(), z.data(), vx.data(), vy.data(), vz.data(), a.data(), x.size()});
  }
  if (avg.snapshots() == 0)
    throw InputError(dir, "averaging/start time",
                     "no snapshot at or after " + std::to_string(scene.averaging.start_time) + " s");
  return avg.finish();
}

}  // namespace shearband::dem
