#include "dem/averaging.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "common/contact_law.h"
#include "common/errors.h"

namespace shearband::dem {

namespace {
enum Q { mass = 0, volume, mom_r, mom_phi, mom_z, mom_omega, count, kin = 7, con = 13, bonds = 19 };
// Tensor components in this order: rr, rphi, rz, phiphi, phiz, zz.
constexpr int tensor_a[6] = {0, 0, 0, 1, 1, 2}, tensor_b[6] = {0, 1, 2, 1, 2, 2};
constexpr int segment_points = 16;  // sub-points of the line integral along a branch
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

void BinAverager::add(const ParticleSample& s, const std::vector<ContactSegment>& contacts) {
  stress_ = stress_ || !contacts.empty();
  coordination_ = coordination_ || s.contacts != nullptr;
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
    if (s.contacts) a[bonds] += s.contacts[i];
    const double u[3] = {v_r, v_phi, s.vz[i]};
    for (int c = 0; c < 6; ++c) a[kin + c] += m * u[tensor_a[c]] * u[tensor_b[c]];
  }
  // Contact stress: -f (x) l spread along the branch by a midpoint rule, each piece
  // in the cylindrical frame at its own position (the integral over the bins is exact).
  for (const auto& c : contacts) {
    for (int k = 0; k < segment_points; ++k) {
      const double t = (k + 0.5) / segment_points;
      const double px = c.start[0] + t * c.branch[0], py = c.start[1] + t * c.branch[1], pz = c.start[2] + t * c.branch[2];
      const double r = std::hypot(px, py);
      const long ir = long(std::floor((r - r0_) / dr_)), iz = long(std::floor(pz / dz_));
      if (ir < 0 || ir >= long(nr) || iz < 0 || iz >= long(nz) || r == 0) continue;
      const double e[3][3] = {{px / r, py / r, 0}, {-py / r, px / r, 0}, {0, 0, 1}};
      double f[3], l[3];
      for (int q = 0; q < 3; ++q) {
        f[q] = e[q][0] * c.force[0] + e[q][1] * c.force[1] + e[q][2] * c.force[2];
        l[q] = e[q][0] * c.branch[0] + e[q][1] * c.branch[1] + e[q][2] * c.branch[2];
      }
      double* a = &acc[quantities * (iz * nr + ir)];
      // Symmetrised: f (x) l is symmetric only on average (torques balance).
      for (int q = 0; q < 6; ++q)
        a[con + q] -= 0.5 * (f[tensor_a[q]] * l[tensor_b[q]] + f[tensor_b[q]] * l[tensor_a[q]]) / segment_points;
    }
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
  if (stress_) add_stress_fields(d);
  if (coordination_) {
    auto& z_field = d.add("coordination");
    for (std::size_t b = 0; b < nr * nz; ++b) {
      double contacts_sum = 0, particles = 0;
      for (const auto& snap : per_snapshot_) {
        contacts_sum += snap[quantities * b + bonds];
        particles += snap[quantities * b + count];
      }
      if (particles > 0) z_field[b] = contacts_sum / particles;
    }
  }
  d.fit_bands();
  return d;
}

void BinAverager::add_stress_fields(FieldsData& d) const {
  const std::size_t nr = r_.size(), nz = z_.size(), n = snapshots_;
  static const char* names[6] = {"sigma_rr", "sigma_rphi", "sigma_rz", "sigma_phiphi", "sigma_phiz", "sigma_zz"};
  for (const char* name : names) d.add(name);
  for (const char* name : {"pressure", "sigma_max", "sigma_mid", "sigma_min", "shear_stress", "deviator", "anisotropy",
                           "mu", "inertial_number", "pressure_stderr"})
    d.add(name);
  d.numbers["stress_sign_compression_positive"] = 1;
  for (std::size_t iz = 0; iz < nz; ++iz)
    for (std::size_t ir = 0; ir < nr; ++ir) {
      const std::size_t b = iz * nr + ir;
      const double volume_bin = bin_volume(ir);
      double sigma[6] = {}, p_sum = 0, p_sum2 = 0;
      for (const auto& snap : per_snapshot_) {
        const double* a = &snap[quantities * b];
        double s_snap[6];
        for (int c = 0; c < 6; ++c) {
          // Kinetic part: (1/V) [sum m u u - M U U], U the bin's mean velocity in this snapshot.
          double kinetic = a[kin + c];
          if (a[mass] > 0) {
            const double U[3] = {a[mom_r] / a[mass], a[mom_phi] / a[mass], a[mom_z] / a[mass]};
            kinetic -= a[mass] * U[tensor_a[c]] * U[tensor_b[c]];
          }
          s_snap[c] = (a[con + c] + kinetic) / volume_bin;
          sigma[c] += s_snap[c] / n;
        }
        const double p = (s_snap[0] + s_snap[3] + s_snap[5]) / 3;
        p_sum += p;
        p_sum2 += p * p;
      }
      if (!(d.fields["samples"][b] > 0)) continue;
      for (int c = 0; c < 6; ++c) d.fields[names[c]][b] = sigma[c];
      const double p = (sigma[0] + sigma[3] + sigma[5]) / 3;
      d.fields["pressure"][b] = p;
      if (n >= 2) d.fields["pressure_stderr"][b] = std::sqrt(std::max(0.0, (p_sum2 - n * (p_sum / n) * (p_sum / n)) / (n - 1)) / n);
      Eigen::Matrix3d m;
      m << sigma[0], sigma[1], sigma[2], sigma[1], sigma[3], sigma[4], sigma[2], sigma[4], sigma[5];
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(m, Eigen::EigenvaluesOnly);
      d.fields["sigma_min"][b] = eig.eigenvalues()[0];
      d.fields["sigma_mid"][b] = eig.eigenvalues()[1];
      d.fields["sigma_max"][b] = eig.eigenvalues()[2];
      const double tau = std::hypot(sigma[1], sigma[4]);  // Eq. (3)
      const Eigen::Matrix3d dev = m - p * Eigen::Matrix3d::Identity();
      const double sd = std::sqrt(0.5 * (dev.array() * dev.array()).sum());  // sqrt(J2)
      d.fields["shear_stress"][b] = tau;
      d.fields["deviator"][b] = sd;
      if (p > 0) {
        d.fields["anisotropy"][b] = sd / p;
        d.fields["mu"][b] = tau / p;
        const double rate = d.fields["strain_rate"][b];
        d.fields["inertial_number"][b] = rate * d.d_mean / std::sqrt(p / d.rho_p);
      }
    }
}

}  // namespace shearband::dem

#include <algorithm>
#include <filesystem>
#include <unordered_map>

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
    // Contacts: the share of each branch inside the flow (see ContactSegment).
    const auto ids = f.read_int64("/particles/id");
    std::unordered_map<std::int64_t, std::size_t> index;
    for (std::size_t i = 0; i < ids.size(); ++i) index[ids[i]] = i;
    const auto pair = f.read_int64("/contacts/pair");
    const auto force = f.read_double("/contacts/force"), branch = f.read_double("/contacts/branch");
    if (force.size() != 3 * (pair.size() / 2) || branch.size() != force.size())
      throw InputError(file, "", "contact datasets of different lengths");
    std::vector<ContactSegment> contacts;
    contacts.reserve(pair.size() / 2);
    for (std::size_t c = 0; c < pair.size() / 2; ++c) {
      const auto i = index.find(pair[2 * c]);
      if (i == index.end()) throw InputError(file, "", "a contact names particle " + std::to_string(pair[2 * c]) + ", which is not in the snapshot");
      ContactSegment seg{};
      double share = 1;
      if (pair[2 * c + 1] >= 0) {
        const auto j = index.find(pair[2 * c + 1]);
        if (j == index.end()) throw InputError(file, "", "a contact names a particle that is not in the snapshot");
        if (motion[j->second] != 0) share = radius[i->second] / (radius[i->second] + radius[j->second]);
      }
      for (int q = 0; q < 3; ++q) {
        seg.start[q] = pos[3 * i->second + q];
        seg.branch[q] = share * branch[3 * c + q];
        seg.force[q] = force[3 * c + q];
      }
      contacts.push_back(seg);
    }
    // Contacts per mobile particle (each contact counts for both partners, walls included).
    std::vector<double> per_particle(motion.size(), 0.0), mobile_contacts;
    for (std::size_t c = 0; c < pair.size() / 2; ++c) {
      per_particle[index[pair[2 * c]]] += 1;
      if (pair[2 * c + 1] >= 0) per_particle[index[pair[2 * c + 1]]] += 1;
    }
    for (std::size_t i = 0; i < motion.size(); ++i)
      if (motion[i] == 0) mobile_contacts.push_back(per_particle[i]);
    dem::ParticleSample sample{x.data(), y.data(), z.data(), vx.data(), vy.data(), vz.data(), a.data(), x.size()};
    sample.contacts = mobile_contacts.data();
    avg.add(sample, contacts);
  }
  if (avg.snapshots() == 0)
    throw InputError(dir, "averaging/start time",
                     "no snapshot at or after " + std::to_string(scene.averaging.start_time) + " s");
  return avg.finish();
}

}  // namespace shearband::dem
