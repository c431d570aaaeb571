// Micro-macro averaging (DESIGN.md §3): particles and contacts -> continuum
// fields on a grid in (r, z) (ring cells, averaged over the sector angle) or
// (x, z) (the box, averaged over y).
//
// Two kernels share everything but the deposit:
//  - bins: toroidal bins of averaging/dr x averaging/dz; a particle counts in
//  the
//    bin of its centre, a contact branch in the bins it crosses;
//  - gaussian: an axisymmetric Gaussian of width w = averaging/width in (r, z),
//    W = G(r - r_i) G(z - z_i) / (Phi r N_i), cut at 3 w. Dividing by Phi r
//    makes its integral over the toroidal volume (dV = Phi r dr dz) exactly the
//    product of the two 1-d Gaussian integrals, and N_i (that product over the
//    part of the window inside the walls) makes it 1: mass is conserved next to
//    walls too. Fields are point values at the grid points.
// Samples are summed into time blocks of averaging/block interval; standard
// errors come from the spread of the block means (blocks longer than the
// correlation time make them honest).
//
// Fields: volume fraction, density, coordination, fabric (Luding's
// volume-weighted sum over contacts of n (x) n), velocities, omega,
// omega/Omega, strain rate by Eq. (1) (d1, d2, theta), the stress by Eq. (2)
// (contact part spread along each branch, kinetic part), p, eigenvalues and
// eigenvectors, |tau| (Eq. 3), sigma_D, anisotropy, mu, I, co-axiality of
// stress and strain rate; per-bin sample counts.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/fields_file.h"
#include "common/frame.h"
#include "common/scene.h"

namespace shearband
{
  class Hdf5File;
}

namespace shearband::averaging
{

  // One sample's particles as the averaging needs them (mobile ones only).
  struct ParticleSample
  {
    const double *x, *y, *z, *vx, *vy, *vz, *radius;
    std::size_t   count;
    const double *contacts = nullptr; // per particle: its number of contacts
                                      // (walls included), optional
    const double *fabric =
      nullptr; // per particle: sum over its contacts of n (x) n, Cartesian
               // xx, xy, xz, yy, yz, zz (6 per particle), optional
  };

  // A contact's share of the flow: the segment from `start` along `branch`
  // carries -force (x) branch (compression positive); force acts on the
  // particle at `start`. Mobile pairs: centre to centre. Walls: centre to the
  // contact point. Glued particles: centre to the contact point only (the
  // half-branch inside the flow).
  struct ContactSegment
  {
    double start[3], branch[3], force[3];
  };

  // One sample on an averager's grid: what Averager::add sums into the
  // sample's block.
  struct GridSample
  {
    std::vector<double> sums;
    bool                stress = false, coordination = false, fabric = false;
  };

  class Averager
  {
  public:
    explicit Averager(const Scene &scene);
    // time: the sample's simulated time, which decides its block.
    void
    add(const ParticleSample              &sample,
        const std::vector<ContactSegment> &contacts = {},
        double                             time     = 0);
    // The same in two steps, so that averagers of one grid (the fields and
    // the time windows) share a sample's deposit.
    GridSample
    on_grid(const ParticleSample              &sample,
            const std::vector<ContactSegment> &contacts) const;
    void
    add(const GridSample &sample, double time);
    // True if on_grid gives the same for both.
    bool
    same_grid(const Averager &other) const;
    std::size_t
    samples() const;
    std::size_t
    blocks() const
    {
      return blocks_.size();
    }
    FieldsData
    finish() const;
    // Every block on its own as a time window (DESIGN.md: the start-up
    // transient for the evolution law): adds /windows/time and /windows/NAME to
    // `d`.
    void
    add_windows(FieldsData &d) const;

    const std::vector<double> &
    r_centres() const
    {
      return r_;
    } // x for the box
    const std::vector<double> &
    z_centres() const
    {
      return z_;
    }
    double
    cell_volume(std::size_t ir) const; // the bin around grid column ir

    // The accumulated state (for checkpoints, so a resumed run loses no
    // sample).
    void
    save(Hdf5File &file, const std::string &group) const;
    void
    load(const Hdf5File &file, const std::string &group);

  private:
    struct Block
    {
      long index = 0; // covers [t0 + index B, t0 + (index + 1) B), t0 =
                      // averaging/start time
      double              time_sum  = 0; // of its samples' times
      double              last_time = 0; // its latest sample's time
      std::size_t         samples   = 0;
      std::vector<double> sums;
    };
    template <class Visit>
    void
    deposit(double c1, double c2, Visit &&visit) const;
    // bins kernel: the bin of the point (c1, z), or -1 outside the grid
    long
    bin_of(double c1, double c2) const;
    void
    add_contact_stress(const std::vector<ContactSegment> &contacts,
                       std::vector<double>               &acc) const;
    FieldsData
    finish_blocks(std::size_t first,
                  std::size_t last,
                  bool        fit) const; // blocks [first, last)
    std::size_t
    samples(std::size_t first, std::size_t last) const;
    void
    add_stress_fields(FieldsData &d, const std::vector<Block> &blocks) const;
    void
    add_fabric_fields(FieldsData &d, const std::vector<Block> &blocks) const;

    const Scene &scene_;
    bool         box_, gaussian_;
    double c0_, dc_, dz_, extent_, sector_, omega_drive_, width_, wall_lo_,
      wall_hi_, period_;
    std::vector<double> r_, z_;
    std::vector<double> inv_cell_volume_; // per grid column
    bool                coordination_ = false, stress_ = false, fabric_ = false;
    std::vector<Block>  blocks_;
  };

} // namespace shearband::averaging

namespace shearband::averaging
{

  // Adds a frame to the averager (mobile particles, contact shares inside the
  // flow, contact counts, fabric). `where` names the source in error messages.
  void
  add_frame(Averager &averager, const Frame &frame, const std::string &where);
  // The same frame to several averagers, each grid's deposit computed once.
  void
  add_frame(const std::vector<Averager *> &averagers,
            const Frame                   &frame,
            const std::string             &where);

  // Averages the snapshots DIR/snapshots/snapshot_*.h5 with time >=
  // averaging/start time. Throws InputError when there are none (naming the
  // directory).
  FieldsData
  average_snapshots(const Scene &scene, const std::string &run_directory);

  // The scene text a snapshot was written with (to re-read it when no --scene
  // is given).
  std::string
  snapshot_scene_text(const std::string &run_directory);

} // namespace shearband::averaging
