// Micro-macro averaging with the seed's kernel: toroidal bins of dr x dz over the
// sector angle, time-averaged over snapshots (DESIGN.md §3). This first version
// computes volume fraction, density, v_r, v_phi, v_z, omega, omega/Omega, strain
// rate (Eq. 1), d1, d2, theta, samples, with standard errors from block averages
// (one block per snapshot), the erf band fit per height, and - when contacts are
// given - the stress tensor (Eq. 2, contact + kinetic part, compression positive,
// each branch spread along its length over the bins it crosses) with p, its
// eigenvalues, |tau| (Eq. 3), sigma_D = sqrt(J2), anisotropy, mu and I, and the
// coordination number.
// Not yet: the Gaussian kernel, the box in (x, z); asking for them is an error.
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
  const double* contacts = nullptr;  // per particle: its number of contacts (walls included), optional
};

// A contact's share of the flow: the segment from `start` along `branch` carries
// -force (x) branch (compression positive); force acts on the particle at `start`.
// Mobile pairs: centre to centre. Walls: centre to the contact point. Glued
// particles: centre to the contact point only (the half-branch inside the flow).
struct ContactSegment {
  double start[3], branch[3], force[3];
};

class BinAverager {
 public:
  explicit BinAverager(const Scene& scene);  // throws NotImplemented for what is not built
  void add(const ParticleSample& sample, const std::vector<ContactSegment>& contacts = {});
  std::size_t snapshots() const { return snapshots_; }
  FieldsData finish() const;

  const std::vector<double>& r_centres() const { return r_; }
  const std::vector<double>& z_centres() const { return z_; }
  double bin_volume(std::size_t ir) const;  // toroidal bin volume over the sector

 private:
  const Scene& scene_;
  double r0_, dr_, dz_, sector_, omega_drive_;
  void add_stress_fields(FieldsData& d) const;
  std::vector<double> r_, z_;
  // Per snapshot and bin: mass, particle volume, m v_r, m v_phi, m v_z, m omega, count,
  // m u_a u_b (6, cylindrical), contact stress integral (6, cylindrical), contacts.
  static constexpr int quantities = 20;
  bool coordination_ = false;  // contact counts were given
  bool stress_ = false;  // contacts were given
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
