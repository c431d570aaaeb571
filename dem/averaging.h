// Micro-macro averaging with the seed's kernel: toroidal bins of dr x dz over the
// sector angle, time-averaged over snapshots (DESIGN.md §3). This first version
// computes the kinematic fields - volume fraction, density, v_r, v_phi, v_z, omega,
// omega/Omega, strain rate (Eq. 1), d1, d2, theta, samples, with standard errors
// from block averages (one block per snapshot) - and the erf band fit per height.
// Not yet: the stress tensor and what derives from it, the Gaussian kernel, the box
// in (x, z); asking for them is an error, not silent output.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/fields_file.h"
#include "common/scene.h"

namespace shearband::dem {

// One snapshot's particles as the averaging needs them (mobile ones only).
struct ParticleSample {
  const double *x, *y, *z, *vx, *vy, *vz, *radius;
  std::size_t count;
};

class BinAverager {
 public:
  explicit BinAverager(const Scene& scene);  // throws NotImplemented for what is not built
  void add(const ParticleSample& sample);
  std::size_t snapshots() const { return snapshots_; }
  FieldsData finish() const;

  const std::vector<double>& r_centres() const { return r_; }
  const std::vector<double>& z_centres() const { return z_; }
  double bin_volume(std::size_t ir) const;  // toroidal bin volume over the sector

 private:
  const Scene& scene_;
  double r0_, dr_, dz_, sector_, omega_drive_;
  std::vector<double> r_, z_;
  // Per snapshot and bin: mass, particle volume, m v_r, m v_phi, m v_z, m omega, count.
  static constexpr int quantities = 7;
  std::vector<std::vector<double>> per_snapshot_;
  std::size_t snapshots_ = 0;
};

}  // namespace shearband::dem

namespace shearband::dem {

// Averages the snapshots DIR/snapshots/snapshot_*.h5 with time >= averaging/start
// time. Throws InputError when there are none (naming the directory).
FieldsData average_snapshots(const Scene& scene, const std::string& run_directory);

// The scene text a snapshot was written with (to re-read it when no --scene is given).
std::string snapshot_scene_text(const std::string& run_directory);

}  // namespace shearband::dem
