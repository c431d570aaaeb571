// The DEM system: particles, container, contact law, neighbour list and the
// velocity-Verlet step, and the threaded schedule that runs them. The rooms it
// calls are free of threads: the contact law (contact_force.h), the force loop
// (pair_forces.h), the integrator, the periodic images, the neighbour search
// and the load balance. Kernels are specialised at compile time: a
// frictionless scene runs a loop with no tangential history and no rotations.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/scene.h"
#include "dem/contact_force.h"
#include "dem/geometry.h"
#include "dem/integrator.h"
#include "dem/load_balance.h"
#include "dem/neighbour_search.h"
#include "dem/pair_forces.h"
#include "dem/particles.h"
#include "dem/team_barrier.h"

namespace shearband::dem
{

  // A contact as the averaging stage needs it (snapshot output).
  struct ContactRecord
  {
    // id_j = -1 bottom, -2 inner cylinder, -3 outer cylinder (WallId)
    std::int64_t id_i, id_j;
    double       fx, fy, fz; // force on i
    // branch vector from i's centre to j's centre (or to the wall contact)
    double bx, by, bz;
  };

  // Where advance() spends its wall time (since construction), for
  // dem_summary.json and the thread-scaling analysis.
  struct StepTiming
  {
    struct alignas(64) PerThread
    { // one cache line each
      // kick-drift, glued kinematics, ghost refresh, zeroing
      double integrate_seconds = 0;
      // pair and wall forces (the pass ahead of the wait included)
      double pair_seconds = 0;
      // at the step's two barriers (the list rebuild's not included)
      double wait_seconds = 0;
      // adding the other threads' contributions to its rows
      double remote_seconds = 0;
      // integration and forces since the last row split, no waits
      double busy_since_balance = 0;
    };
    std::vector<PerThread> threads;
    // neighbour-list rebuilds (thread 0's wall time; all threads take part)
    double    list_seconds = 0;
    long long list_builds  = 0;
  };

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
    // a contact overlapping more than this fraction of the smaller radius
    // stops the run
    double overlap_limit = 0.05;
    // largest overlap / smaller radius seen since the caller reset it
    double     peak_overlap = 0;
    double     speed_limit  = 0; // > 0: mobile speeds are capped (settling)
    bool       shearing = false; // walls and glued particles move with Omega
    long long  step     = 0;     // steps since the current phase started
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

    // translational + rotational, mobile only
    double
    kinetic_energy() const;
    // sum m g z, mobile only
    double
    gravitational_energy() const;
    // sum k delta^2 / 2 over contacts (incl. walls)
    double
    elastic_energy() const;
    std::vector<ContactRecord>
    contacts() const;
    // time origin of the drive: now
    void
    start_shearing();
    // glued positions/velocities at time()
    void
    set_glued_kinematics();
    // a glued particle beyond half the skin (its half skin) since the list
    // build
    bool
    glued_moved_far() const;
    // the last row split's, per thread
    const std::vector<double> &
    work_shares() const
    {
      return share_;
    }

    // After a checkpoint restored the real particles and the list: re-create
    // the ghost entries and glued kinematics without touching forces or
    // springs.
    void
    attach_restored_list();

  private:
    // --- the container and its walls (system.cc) ---
    void
    refresh_glue_cache();
    void
    wrap_periodic();
    void
    measure_radius_max(); // the cells must cover the largest particle present
    // the first mobile particle outside the domain or NaN
    Fault
    particle_outside() const;
    ForceStep
    force_step() const;
    VerletStep
    verlet_step() const;
    BuiltPositions
    built_positions() const;
    void
    zero_forces(std::size_t begin, std::size_t end);
    void
    compute_forces();
    // every row's pair and wall forces by one thread; the reactions on ghost
    // images stay in their slots (fold_ghost_forces)
    void
    serial_forces();
    // the pass's worst overlap into peak_overlap and, beyond the limit, the
    // fault message (any thread may call it)
    void
    note_overlap(const WorstOverlap &overlap);

    // --- the list build, by every thread of the team (list_build.cc) ---
    void
    rebuild_list(); // by one thread outside a parallel region
    void
    rebuild_list(int thread, TeamBarrier &team);
    void
    prepare_list_build();
    void
    set_half_skins();
    void
    rank_pairs();
    std::size_t
    search_row(int t, int team) const;
    void
    place_rows();
    void
    copy_rows(int thread);
    void
    finish_list_build();
    void
    balance_rows();

    // --- the threaded step (thread_schedule.cc) ---
    struct StepShared;
    struct StepThread;
    void
    integrate_phase(StepShared &shared, StepThread &th, long long s);
    bool
    forces_ahead_phase(StepShared &shared, StepThread &th);
    bool
    rebuild_phase(StepShared &shared, StepThread &th, bool ahead);
    void
    forces_phase(StepThread &th, bool ahead, bool rebuilt);
    void
    integrate_early_phase(StepThread &th);
    void
    collect_phase(StepThread &th);
    void
    prepare_force_buffers();
    void
    pair_pass(int thread, int parity, const std::vector<std::uint32_t> &rows);
    void
    classify_rows(int thread);
    void
    discard_pair_pass(int thread, int parity);
    void
    add_remote_forces(int thread, int parity);
    using Runs = std::vector<std::pair<std::size_t, std::size_t>>;
    bool
    integrate_runs(const Runs &rows, const Runs &ghosts, bool pending);
    // moves the glued particles, refreshes their images
    int
    glue_thread() const
    {
      return std::max(1, threads) - 1;
    }

    // rows [row_split_[t], row_split_[t+1]) belong to thread t
    std::vector<std::size_t> row_split_;
    // each row's counted work at the last build (row_work)
    std::vector<double> row_cost_;
    // adaptive balance: each thread's share of the counted work
    std::vector<double> share_;
    // the counted work of each thread's rows at the last split
    std::vector<double> thread_cost_;
    // and the ghosts [ghost_split_[t], ghost_split_[t+1]) of those rows
    std::vector<std::size_t> ghost_split_;
    // rotating glued particles at drive angle 0
    std::vector<double> glue_x0_, glue_y0_;
    // [begin, end) of rotating glued indices
    std::vector<std::pair<std::size_t, std::size_t>> glue_runs_;
    std::size_t glue_rotating_ = 0; // their count
    // the rotating glued particle farthest from the axis
    std::size_t glue_farthest_ = 0;

    // One per thread, for contributions outside its rows. Cache-line aligned:
    // the threads write their own `touched` while reading the other members.
    // The reader (the owner of the rows) zeroes what it took, which measured
    // faster than the writer resetting its own entries
    // (bench/notes/2026-12-17-dem-threads.md).
    struct alignas(64) RemoteForces
    {
      std::vector<double> f;    // fx, fy, fz (, tx, ty, tz) blocks of `stride`
      std::vector<char>   flag; // index already in `touched`
      std::vector<std::uint32_t> touched;
      std::size_t                stride = 0; // >= n_total
    };
    // [parity * threads + t]: steps alternate between two sets
    std::vector<RemoteForces> remote_;
    // A thread's rows whose partners it alone writes (its rows, the ghosts it
    // refreshes, glued particles at rest): their forces need nobody else's
    // integration. The others are its boundary rows. And its rows that no
    // other thread reads (as a partner, or through a ghost image) and that
    // therefore take no contribution from another thread: once its own passes
    // are done their forces are complete, and it integrates them (early)
    // before it waits for the others; the rest (late) after the wait. As
    // [begin, end) runs of rows and of their ghost images.
    struct alignas(64) RowClasses
    {
      std::vector<std::uint32_t> interior, boundary;
      Runs early_rows, late_rows, early_ghosts, late_ghosts;
      // per row of the thread: scratch of classify_rows
      std::vector<char> read_by_others;
      long long         split = -1; // the split_version_ they were made for
    };
    std::vector<RowClasses> row_classes_;
    long long               split_version_ = 0; // counts the row splits
    CellSearch              search_;
    // axes of the cell order, fastest first
    std::array<int, 3> cell_axes_     = {0, 1, 2};
    double             worst_overlap_ = 0;
    std::string        overlap_message_;
  };

} // namespace shearband::dem
