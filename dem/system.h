// The DEM system: particles, container, contact law, neighbour list and the
// velocity-Verlet step. One class, kernels specialised at compile time: a
// frictionless scene runs a kernel with no tangential history and no rotations.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/scene.h"
#include "dem/geometry.h"
#include "dem/particles.h"
#include "dem/team_barrier.h"

namespace shearband::dem
{

  struct ContactParameters
  {
    double kn = 0, gamma_n = 0; // N/m, kg/s
    double friction = 0;        // Coulomb coefficient; 0 = frictionless kernel
    double kt = 0, gamma_t = 0; // N/m, kg/s
  };

  // Half neighbour list in compressed rows, one row per mobile particle.
  struct NeighbourList
  {
    std::vector<std::uint32_t> row_start; // n_mobile + 1
    std::vector<std::uint32_t>
      partner; // indices into the particle arrays (incl. ghosts)
    std::vector<std::uint32_t>
      ghost_source; // per ghost: index of the real particle
    std::vector<std::uint8_t>
                        ghost_image; // per ghost: index into System::images
    std::vector<double> x_built, y_built,
      z_built; // real positions at the last build
    long long builds           = 0;
    long long steps_since_sort = 0;
  };

  // A contact as the averaging stage needs it (snapshot output).
  struct ContactRecord
  {
    std::int64_t id_i,
      id_j;            // id_j = -1 bottom, -2 inner cylinder, -3 outer cylinder
    double fx, fy, fz; // force on i
    double bx, by, bz; // branch vector from i's centre to j's centre (or to the
                       // wall contact point)
  };

  // Where advance() spends its wall time (since construction), for
  // dem_summary.json and the thread-scaling analysis in bench/README.md.
  struct StepTiming
  {
    struct alignas(64) PerThread
    { // one cache line each
      double integrate_seconds =
        0; // kick-drift, glued kinematics, ghost refresh, zeroing
      double pair_seconds =
        0; // pair and wall forces (the pass ahead of the wait included)
      double wait_seconds =
        0; // at the step's two barriers (the list rebuild's not included)
      double remote_seconds =
        0; // adding the other threads' contributions to its rows
      double busy_since_balance =
        0; // integration and forces since the last row split, no waits
    };
    std::vector<PerThread> threads;
    double list_seconds = 0; // neighbour-list rebuilds (thread 0's wall time;
                             // all threads take part)
    long long list_builds = 0;
  };

  // The adaptive load balance's update of the threads' shares of the counted
  // work: in proportion to each thread's speed (its counted work `cost` per
  // `busy` second since the last split), half-way from the old shares so that
  // one noisy interval does not swing the split. Unchanged until every thread
  // has a measurement.
  std::vector<double>
  adapt_shares(const std::vector<double> &shares,
               const std::vector<double> &cost,
               const std::vector<double> &busy);

  // What stopped a step (empty message: none).
  struct Fault
  {
    std::string message;
    explicit    operator bool() const
    {
      return !message.empty();
    }
  };

  class System
  {
  public:
    System(const Scene &scene, const Geometry &geometry);

    Particles                   particles;
    Geometry                    geometry;
    ContactParameters           contact;
    NeighbourList               list;
    std::vector<ImageTransform> images;

    double dt               = 0;
    double gravity          = 0;
    double skin             = 0;
    double radius_max       = 0;
    int    threads          = 1;
    int    sort_interval    = 1000;
    bool   adaptive_balance = false; // dem/load balance = adaptive
    double overlap_limit    = 0.05;  // a contact overlapping more than this
                                 // fraction of the smaller radius stops the run
    double peak_overlap =
      0; // largest overlap / smaller radius seen since the caller reset it
    double speed_limit = 0; // > 0: mobile speeds are capped (gentle settling)
    bool   shearing    = false; // walls and glued particles move with Omega
    long long  step    = 0;     // steps since the current phase started
    StepTiming timing;
    double
    time() const
    {
      return step * dt;
    }

    // Call once the particles are in place (or restored): builds the list and
    // the forces at the current state, so that advance() can start.
    void
    initialise();
    // Velocity-Verlet steps; returns a fault instead of running on after one.
    Fault
    advance(long long steps);

    double
    kinetic_energy() const; // translational + rotational, mobile only
    double
    gravitational_energy() const; // sum m g z, mobile only
    double
    elastic_energy() const; // sum k delta^2 / 2 over contacts (incl. walls)
    std::vector<ContactRecord>
    contacts() const;
    void
    start_shearing(); // time origin of the drive: now
    void
    set_glued_kinematics(); // glued positions/velocities at time()
    bool
    glued_moved_far()
      const; // a glued particle beyond half the skin since the list build
    const std::vector<double> &
    work_shares() const
    {
      return share_;
    } // the last row split's, per thread

    // After a checkpoint restored the real particles and the list: re-create
    // the ghost entries and glued kinematics without touching forces or
    // springs.
    void
    attach_restored_list();

  private:
    Fault
    particle_outside()
      const; // the first mobile particle outside the domain or NaN
    void
    rebuild_list(); // by one thread outside a parallel region
    void
    rebuild_list(int thread, TeamBarrier &team); // by every thread of the team
    void
    prepare_list_build();
    void
    rank_pairs();
    std::size_t
    search_row(int t, int team) const;
    void
    search_rows(int thread, int team);
    void
    place_rows();
    void
    copy_rows(int thread);
    void
    finish_list_build();
    double
    row_work(std::size_t   i,
             std::uint32_t k_begin,
             std::uint32_t k_end,
             const double *x,
             const double *y,
             const double *z)
      const; // at these positions (of every particle and ghost)
    void
    wrap_periodic();
    void
    sort_by_cell();
    void
    make_ghosts();
    void
    attach_ghost_metadata();
    void
    measure_radius_max(); // the cell size must cover the largest particle
                          // present
    void
    refresh_ghosts();
    void
    refresh_ghosts(std::size_t begin, std::size_t end);
    void
    zero_forces(std::size_t begin, std::size_t end);
    void
    kick(std::size_t begin, std::size_t end);
    bool
    kick_drift(std::size_t begin, std::size_t end, bool pending_kick);
    void
    compute_forces();
    void
    prepare_force_buffers();
    // Rows [row_split_[thread], row_split_[thread+1]), or the listed ones of
    // them.
    template <bool Friction, bool Threaded>
    void
    pair_forces(int                               thread,
                int                               parity = 0,
                const std::vector<std::uint32_t> *rows   = nullptr);
    void
    pair_pass(int thread, int parity, const std::vector<std::uint32_t> &rows);
    void
    classify_rows(int thread);
    void
    discard_pair_pass(int thread, int parity);
    void
    fold_ghost_forces();
    void
    rotate_particle(std::size_t i, const ImageTransform &t);

    void
    refresh_glue_cache();
    void
    balance_rows();
    std::vector<std::size_t>
      row_split_; // rows [row_split_[t], row_split_[t+1]) belong to thread t
    std::vector<double>
      row_cost_; // each row's counted work at the last build (row_work)
    std::vector<double>
      share_; // adaptive balance: each thread's share of the counted work
    std::vector<double>
      thread_cost_; // the counted work of each thread's rows at the last split
    std::vector<std::size_t> ghost_split_; // and the ghosts [ghost_split_[t],
                                           // ghost_split_[t+1]) of those rows
    int
    glue_thread() const
    {
      return std::max(1, threads) - 1;
    } // moves the glued particles, refreshes their images
    std::vector<double> glue_x0_,
      glue_y0_; // rotating glued particles at drive angle 0
    std::vector<std::pair<std::size_t, std::size_t>>
                glue_runs_; // [begin, end) of rotating glued indices
    std::size_t glue_farthest_ =
      0; // the rotating glued particle farthest from the axis
    // One per thread, for contributions outside its rows. Cache-line aligned:
    // the threads write their own `touched` while reading the other members.
    // The reader (the owner of the rows) zeroes what it took, which measured
    // faster than the writer resetting its own entries
    // (bench/notes/2026-12-17-dem-threads.md).
    struct alignas(64) RemoteForces
    {
      std::vector<double> f;    // fx, fy, fz (, tx, ty, tz) blocks of n_total
      std::vector<char>   flag; // index already in `touched`
      std::vector<std::uint32_t> touched;
    };
    void
    add_remote_forces(int thread, int parity);
    std::vector<RemoteForces>
      remote_; // [parity * threads + t]: steps alternate between two sets
    // A thread's rows whose partners it alone writes (its rows, the ghosts it
    // refreshes, glued particles at rest): their forces need nobody else's
    // integration. The others are its boundary rows. And its rows that no other
    // thread reads (as a partner, or through a ghost image) and that therefore
    // take no contribution from another thread: once its own passes are done
    // their forces are complete, and it integrates them (early) before it waits
    // for the others; the rest (late) after the wait. As [begin, end) runs of
    // rows and of their ghost images.
    using Runs = std::vector<std::pair<std::size_t, std::size_t>>;
    struct alignas(64) RowClasses
    {
      std::vector<std::uint32_t> interior, boundary;
      Runs early_rows, late_rows, early_ghosts, late_ghosts;
      std::vector<char>
        read_by_others;     // per row of the thread: scratch of classify_rows
      long long split = -1; // the split_version_ they were made for
    };
    bool
    integrate_runs(const Runs &rows, const Runs &ghosts, bool pending);
    std::vector<RowClasses> row_classes_;
    long long split_version_ = 0; // counts the row splits (balance_rows)
    struct CellSearch
    { // the cell index of one list build, and each thread's rows of it
      int                        nx = 1, ny = 1, nz = 1;
      std::vector<int>           cell;
      std::vector<std::uint32_t> start, order;
      std::vector<std::int64_t>
        key; // per particle: which of a pair's rows takes it (rank_pairs)
      struct alignas(64) Rows
      {
        std::size_t first  = 0,
                    offset = 0; // first row; where its partners go in the list
        std::vector<std::uint32_t> count, partner;
      };
      std::vector<Rows> rows;
    } search_;
    std::array<int, 3> cell_axes_ =
      {0, 1, 2}; // axes of the cell order, fastest first (CellGrid)
    double      worst_overlap_ = 0;
    std::string overlap_message_;
  };

} // namespace shearband::dem
