// The threaded step: the rooms (integrator, force loop, periodic images, list
// build) scheduled over a team of threads with barriers of our own
// (team_barrier.h says why not OpenMP's). No thread writes the forces of
// another's rows: those go to its remote buffer, which the owner adds.
#include <omp.h>

#include <algorithm>
#include <type_traits>

#include "dem/periodic_images.h"
#include "dem/system.h"

namespace shearband::dem
{

  namespace
  {

    // A thread's reactions: a ghost image's go to its source, in the source's
    // frame, so that no ghost slot is shared between threads; onto the
    // partner if it is one of the thread's rows, else into its remote buffer.
    template <bool Friction>
    struct ThreadedReactions
    {
      double *fx, *fy, *fz, *tx, *ty, *tz;
      double *remote; // blocks fx, fy, fz (, tx, ty, tz) of `stride`
      char   *remote_flag;
      std::vector<std::uint32_t> *touched;
      std::size_t                 stride, n_mobile, n_real, row_begin, row_end;
      const std::uint32_t        *ghost_source;
      const std::uint8_t         *ghost_image;
      const ImageTransform       *images;

      void
      add(std::size_t j,
          double      rx,
          double      ry,
          double      rz,
          double      qx,
          double      qy,
          double      qz)
      {
        // Most partners are the thread's own rows: one unsigned compare.
        if (j - row_begin < row_end - row_begin)
          {
            subtract(j, rx, ry, rz, qx, qy, qz);
            return;
          }
        std::size_t jt = j;
        if (j >= n_real)
          {
            const std::size_t     g     = j - n_real;
            const ImageTransform &image = images[ghost_image[g]];
            jt                          = ghost_source[g];
            image.apply_inverse_vector(rx, ry);
            if constexpr (Friction)
              image.apply_inverse_vector(qx, qy);
          }
        if (jt >= n_mobile && jt < n_real)
          return; // glued: moved as the walls prescribe
        if (jt >= row_begin && jt < row_end)
          {
            subtract(jt, rx, ry, rz, qx, qy, qz);
            return;
          }
        if (!remote_flag[jt])
          {
            remote_flag[jt] = 1;
            touched->push_back(std::uint32_t(jt));
          }
        const std::size_t m = stride;
        remote[jt] -= rx;
        remote[m + jt] -= ry;
        remote[2 * m + jt] -= rz;
        if constexpr (Friction)
          {
            remote[3 * m + jt] -= qx;
            remote[4 * m + jt] -= qy;
            remote[5 * m + jt] -= qz;
          }
      }

      void
      subtract(std::size_t j,
               double      rx,
               double      ry,
               double      rz,
               double      qx,
               double      qy,
               double      qz)
      {
        fx[j] -= rx;
        fy[j] -= ry;
        fz[j] -= rz;
        if constexpr (Friction)
          {
            tx[j] -= qx;
            ty[j] -= qy;
            tz[j] -= qz;
          }
      }
    };

  } // namespace

  // --- one step's shared and per-thread state ---

  struct System::StepShared
  {
    StepShared(int threads, long long steps)
      : moved(threads, 0)
      , team(threads)
      , steps(steps)
    {}
    Fault             fault;
    bool              stop = false, glued_moved = false;
    std::vector<char> moved; // per thread: a row moved beyond its half skin
    TeamBarrier       team;
    long long         steps;
  };

  struct System::StepThread
  {
    int                    t      = 0;
    int                    parity = 0; // which set of remote buffers
    long long              s      = 0; // the step of this advance()
    RowClasses            *classes;
    StepTiming::PerThread *clock;
    double                 last = 0; // the end of the last timed interval
    // the early rows integrated in the last step's tail, and whether one of
    // them moved far
    bool early_done = false, early_far = false;

    // The time since the last interval into `field` (and into the balance's
    // busy time).
    void
    lap(double StepTiming::PerThread::*field, bool busy)
    {
      const double now = omp_get_wtime();
      clock->*field += now - last;
      if (busy)
        clock->busy_since_balance += now - last;
      last = now;
    }
  };

  // A step:
  // 1. each thread integrates its rows (those not integrated ahead, step 4),
  //    refreshes the ghost images of their sources and zeroes its rows'
  //    forces; the last thread, which owns the images of the glued particles,
  //    advances the clock and moves the walls; then it arrives;
  // 2. before waiting for the others, it computes the forces of its interior
  //    rows (classify_rows), which read nothing another thread has just
  //    written. If the wait then shows that the list must be rebuilt, that
  //    pass is undone;
  // 3. after the wait: the list rebuild if one is due, then the boundary rows;
  // 4. it arrives, and before waiting for the others it integrates for the
  //    next step its early rows (rows no other thread reads, whose forces are
  //    therefore complete); after the wait, it adds to its other (late) rows
  //    what the others' buffers hold for them, and step 1 of the next step
  //    integrates those.
  // So both meetings of a step are split in two, with work in between that
  // needs nobody else's: a thread that is ahead (a faster core, less work
  // this step) does not idle. After a fault the early rows may be half a step
  // ahead (the run stops). Steps alternate between two sets of buffers, so that
  // a thread may fill the next set while another still reads the last one.
  Fault
  System::advance(long long steps)
  {
    if (steps <= 0)
      return {};
    overlap_message_.clear();
    prepare_force_buffers();
    if (timing.threads.size() < std::size_t(threads))
      timing.threads.resize(threads);
    if (row_classes_.size() < std::size_t(threads))
      row_classes_.resize(threads);
    StepShared shared(threads, steps);
#pragma omp parallel num_threads(threads) if (threads > 1)
    {
      StepThread th;
      th.t       = omp_get_thread_num();
      th.classes = &row_classes_[th.t];
      th.clock   = &timing.threads[th.t];
      th.last    = omp_get_wtime();
      // The rows and the barrier are for `threads` threads; a runtime that
      // gives fewer (OMP_THREAD_LIMIT, nesting) must not start the loop (all
      // threads see the same).
      const bool full_team = omp_get_num_threads() == std::max(1, threads);
      if (!full_team && th.t == 0)
        shared.fault.message =
          "the OpenMP runtime gave " + std::to_string(omp_get_num_threads()) +
          " threads for dem/threads = " + std::to_string(threads) +
          " (OMP_THREAD_LIMIT?)";
      bool finished = full_team;
      for (long long s = 0; s < steps && full_team; ++s)
        {
          th.s      = s;
          th.parity = int(s & 1);
          integrate_phase(shared, th, s);
          const unsigned ticket = shared.team.arrive();
          const bool     ahead  = forces_ahead_phase(shared, th);
          shared.team.wait(ticket);
          th.lap(&StepTiming::PerThread::wait_seconds, false);
          // Every thread takes the same decision from the same flags.
          const bool rebuild =
            shared.glued_moved || std::any_of(shared.moved.begin(),
                                              shared.moved.end(),
                                              [](char m) { return m != 0; });
          if (rebuild && !rebuild_phase(shared, th, ahead))
            {
              finished = false;
              break;
            }
          forces_phase(th, ahead, rebuild);
          const unsigned ticket_forces = shared.team.arrive();
          if (threads > 1 && s + 1 < steps)
            integrate_early_phase(th);
          shared.team.wait(ticket_forces);
          th.lap(&StepTiming::PerThread::wait_seconds, false);
          // Every thread reads the same overlap_message_ here: it is written
          // only in the force passes (before the barrier) and cleared only
          // after the region.
          if (!overlap_message_.empty())
            {
              finished = false;
              break;
            }
          collect_phase(th);
        }
      if (finished) // the last step's second half kick
        kick(particles, row_split_[th.t], row_split_[th.t + 1], verlet_step());
    }
    Fault fault = std::move(shared.fault);
    if (!overlap_message_.empty())
      {
        fault.message =
          overlap_message_ + " at t = " + std::to_string(time()) + " s";
        overlap_message_.clear();
        worst_overlap_ = 0;
      }
    return fault;
  }

  // Step 1: each thread integrates the rows whose forces it wrote.
  void
  System::integrate_phase(StepShared &shared, StepThread &th, long long s)
  {
    const int  t       = th.t;
    const bool pending = s > 0;
    auto      &classes = *th.classes;
    if (threads == 1)
      shared.moved[t] = kick_drift(particles,
                                   row_split_[t],
                                   row_split_[t + 1],
                                   verlet_step(),
                                   built_positions(),
                                   pending);
    else
      {
        if (classes.split != split_version_)
          classify_rows(t);
        // Early ghosts have mobile sources only (classify_rows): no need to
        // wait for the walls.
        if (!th.early_done)
          th.early_far =
            integrate_runs(classes.early_rows, classes.early_ghosts, pending);
        bool far = th.early_far;
        for (const auto &[b, e] : classes.late_rows)
          far |= kick_drift(
            particles, b, e, verlet_step(), built_positions(), pending);
        shared.moved[t] = far;
      }
    if (t == glue_thread())
      {
        ++step;
        ++list.steps_since_sort;
        set_glued_kinematics();
        shared.glued_moved = glued_moved_far();
      }
    if (threads == 1)
      {
        refresh_ghosts(
          particles, list, images, ghost_split_[t], ghost_split_[t + 1]);
        // Forces on glued particles are never written: only one thread's
        // ghost slots need zeroing.
        zero_forces(row_split_[t], row_split_[t + 1]);
        zero_forces(particles.n_real, particles.n_total);
      }
    else
      {
        for (const auto &[b, e] : classes.late_ghosts)
          refresh_ghosts(particles, list, images, b, e);
        for (const auto &[b, e] : classes.late_rows)
          zero_forces(b, e);
      }
    th.early_done = false;
    th.lap(&StepTiming::PerThread::integrate_seconds, true);
  }

  // Step 2: the interior rows' forces, ahead of the wait, if no row of this
  // thread moved far (else the list is rebuilt). A frictional pass updates the
  // tangential springs in place and cannot be undone: there, nothing is
  // computed ahead.
  bool
  System::forces_ahead_phase(StepShared &shared, StepThread &th)
  {
    const int t = th.t;
    // This set was emptied in step 4 two steps ago, a barrier since.
    if (threads > 1)
      remote_[th.parity * threads + t].touched.clear();
    const bool ahead = threads > 1 && !particles.rotations && !shared.moved[t];
    if (ahead)
      {
        if (th.classes->split != split_version_)
          classify_rows(t);
        pair_pass(t, th.parity, th.classes->interior);
      }
    th.lap(&StepTiming::PerThread::pair_seconds, true);
    return ahead;
  }

  // Step 3, when due: the list rebuild, after the check that every particle is
  // still in the domain. False: the run stops (shared.fault).
  bool
  System::rebuild_phase(StepShared &shared, StepThread &th, bool ahead)
  {
    const int t = th.t;
    if (ahead)
      discard_pair_pass(t, th.parity);
    if (t == 0)
      {
        shared.fault = particle_outside();
        shared.stop  = bool(shared.fault);
      }
    shared.team.wait();
    if (shared.stop)
      return false;
    const double t1 = omp_get_wtime();
    // new rows, ghosts (refreshed) and ghost slots; ends with a barrier
    rebuild_list(t, shared.team);
    if (t == 0)
      {
        timing.list_seconds += omp_get_wtime() - t1;
        ++timing.list_builds;
      }
    // No barrier before the forces: each thread zeroes and then writes only
    // its own rows (and the ghost slots, alone) and its own remote buffers.
    zero_forces(row_split_[t], row_split_[t + 1]);
    if (threads == 1)
      zero_forces(particles.n_real, particles.n_total);
    return true;
  }

  // Step 3: the forces of the rows not computed ahead.
  void
  System::forces_phase(StepThread &th, bool ahead, bool rebuilt)
  {
    th.last = omp_get_wtime(); // the rebuild is timed apart
    if (threads == 1)
      serial_forces();
    else
      {
        if (th.classes->split != split_version_)
          classify_rows(th.t);
        if (!ahead || rebuilt)
          pair_pass(th.t, th.parity, th.classes->interior);
        pair_pass(th.t, th.parity, th.classes->boundary);
      }
    th.lap(&StepTiming::PerThread::pair_seconds, true);
  }

  // Step 4, before the wait: the early rows' forces are complete, so their
  // integration for the next step needs nobody else's, and nobody else reads
  // them.
  void
  System::integrate_early_phase(StepThread &th)
  {
    th.early_far =
      integrate_runs(th.classes->early_rows, th.classes->early_ghosts, true);
    th.early_done = true;
    th.lap(&StepTiming::PerThread::integrate_seconds, true);
  }

  // Step 4, after the wait: the other threads' contributions to this thread's
  // rows (one thread: the ghost slots' to their sources). The next kick needs
  // only those.
  void
  System::collect_phase(StepThread &th)
  {
    if (threads > 1)
      add_remote_forces(th.t, th.parity);
    else
      fold_ghost_forces(particles, list, images);
    th.lap(&StepTiming::PerThread::remote_seconds, true);
  }

  // --- the passes and their buffers ---

  void
  System::pair_pass(int                               thread,
                    int                               parity,
                    const std::vector<std::uint32_t> &rows)
  {
    if (rows.empty())
      return;
    auto         &p = particles;
    RemoteForces &r = remote_[parity * threads + thread];
    WorstOverlap  overlap;
    auto          make = [&](auto friction_tag, auto row_set) {
      constexpr bool       F = decltype(friction_tag)::value;
      ThreadedReactions<F> reactions{p.fx.data(),
                                     p.fy.data(),
                                     p.fz.data(),
                                     F ? p.tx.data() : nullptr,
                                     F ? p.ty.data() : nullptr,
                                     F ? p.tz.data() : nullptr,
                                     r.f.data(),
                                     r.flag.data(),
                                     &r.touched,
                                     r.stride,
                                     p.n_mobile,
                                     p.n_real,
                                     row_split_[thread],
                                     row_split_[thread + 1],
                                     list.ghost_source.data(),
                                     list.ghost_image.data(),
                                     images.data()};
      pair_forces<F>(p, list, force_step(), row_set, reactions, overlap);
    };
    // A thread's rows are often one run (no boundary rows): then as a range.
    const bool one_run = rows.back() - rows.front() + 1 == rows.size();
    if (p.rotations)
      one_run ? make(std::true_type{}, RowRange{rows.front(), rows.size()}) :
                make(std::true_type{}, RowList{rows.data(), rows.size()});
    else
      one_run ? make(std::false_type{}, RowRange{rows.front(), rows.size()}) :
                make(std::false_type{}, RowList{rows.data(), rows.size()});
    note_overlap(overlap);
  }

  void
  System::prepare_force_buffers()
  {
    auto &p = particles;
    if (threads == 1)
      return;
    remote_.resize(2 * threads);
    const std::size_t width = p.rotations ? 6 : 3;
    // Every entry is zero between uses, and the ghost count changes at each
    // list build: the buffers keep their stride while it fits, so that a
    // build does not rewrite megabytes of zeros on one thread.
    for (auto &r : remote_)
      if (r.stride < p.n_total || r.f.size() != width * r.stride)
        {
          r.stride = p.n_total + p.n_total / 16;
          r.f.assign(width * r.stride, 0.0);
          r.flag.assign(r.stride, 0);
          r.touched.clear();
        }
  }

  // Thread `thread` takes from every buffer, in buffer order, what belongs to
  // its rows: the sum is the same for every run with this thread count.
  void
  System::add_remote_forces(int thread, int parity)
  {
    auto             &p     = particles;
    const std::size_t begin = row_split_[thread], end = row_split_[thread + 1];
    double           *f[6]  = {p.fx.data(),
                               p.fy.data(),
                               p.fz.data(),
                               p.tx.data(),
                               p.ty.data(),
                               p.tz.data()};
    const std::size_t width = p.rotations ? 6 : 3;
    for (int u = 0; u < threads; ++u)
      {
        RemoteForces     &r = remote_[parity * threads + u];
        const std::size_t m = r.stride;
        for (const std::uint32_t j : r.touched)
          {
            if (j < begin || j >= end)
              continue;
            for (std::size_t c = 0; c < width; ++c)
              {
                f[c][j] += r.f[c * m + j];
                r.f[c * m + j] = 0;
              }
            r.flag[j] = 0;
          }
      }
  }

  // Undo a pass computed ahead with a list that the step then rebuilt: this
  // thread's forces and its remote buffer back to zero. Frictionless only
  // (springs are not undone).
  void
  System::discard_pair_pass(int thread, int parity)
  {
    auto &p = particles;
    zero_forces(row_split_[thread], row_split_[thread + 1]);
    RemoteForces     &r = remote_[parity * threads + thread];
    const std::size_t m = r.stride, width = p.rotations ? 6 : 3;
    for (const std::uint32_t j : r.touched)
      {
        for (std::size_t c = 0; c < width; ++c)
          r.f[c * m + j] = 0;
        r.flag[j] = 0;
      }
    r.touched.clear();
  }

  // Kick-drift of these rows, refresh of these ghost images, the rows' forces
  // to zero; true if a particle moved beyond its half skin.
  bool
  System::integrate_runs(const Runs &rows, const Runs &ghosts, bool pending)
  {
    bool far = false;
    for (const auto &[b, e] : rows)
      far |=
        kick_drift(particles, b, e, verlet_step(), built_positions(), pending);
    for (const auto &[b, e] : ghosts)
      refresh_ghosts(particles, list, images, b, e);
    for (const auto &[b, e] : rows)
      zero_forces(b, e);
    return far;
  }

  // Which of this thread's rows read only what the thread itself writes in a
  // step's integration: its rows, the ghost images it refreshes, glued
  // particles at rest. Their forces can be computed before the other threads
  // have integrated.
  void
  System::classify_rows(int thread)
  {
    const auto &p  = particles;
    auto       &rc = row_classes_[thread];
    rc.interior.clear();
    rc.boundary.clear();
    const std::size_t begin = row_split_[thread], end = row_split_[thread + 1];
    const std::size_t g_begin = ghost_split_[thread],
                      g_end   = ghost_split_[thread + 1];
    const bool glue_mine      = thread == glue_thread();
    auto       mine           = [&](std::size_t j) {
      if (j < p.n_mobile)
        return j >= begin && j < end;
      if (j < p.n_real)
        return glue_mine || p.motion[j] != Motion::wall_rotating;
      const std::size_t g = j - p.n_real;
      return g >= g_begin && g < g_end;
    };
    for (std::size_t i = begin; i < end; ++i)
      {
        bool interior = true;
        for (std::uint32_t k = list.row_start[i];
             k < list.row_start[i + 1] && interior;
             ++k)
          interior = mine(list.partner[k]);
        (interior ? rc.interior : rc.boundary).push_back(std::uint32_t(i));
      }

    // Early and late rows: which of ours the other threads' rows read.
    auto &read = rc.read_by_others;
    read.assign(end - begin, 0);
    for (int u = 0; u < threads; ++u)
      {
        if (u == thread)
          continue;
        for (std::uint32_t k = list.row_start[row_split_[u]];
             k < list.row_start[row_split_[u + 1]];
             ++k)
          {
            std::size_t j = list.partner[k];
            if (j >= p.n_real)
              j = list.ghost_source[j - p.n_real];
            if (j >= begin && j < end)
              read[j - begin] = 1;
          }
      }
    // Early runs shorter than this stay late: runs are loops, and a short one
    // costs more in overhead than its integration could hide.
    constexpr std::size_t min_early_run = 16;
    rc.early_rows.clear();
    rc.late_rows.clear();
    std::size_t late_from = begin;
    for (std::size_t i = begin; i < end;)
      {
        std::size_t e = i;
        while (e < end && !read[e - begin])
          ++e;
        if (e - i >= min_early_run)
          {
            if (i > late_from)
              rc.late_rows.push_back({late_from, i});
            rc.early_rows.push_back({i, e});
            late_from = e;
          }
        i = e + 1;
      }
    if (end > late_from)
      rc.late_rows.push_back({late_from, end});
    // A ghost image goes with its source: early, late, or (a glued particle at
    // rest, whose image the list build has placed) not refreshed at all.
    // Rewriting it each step, even with the same values, would take its cache
    // lines from the threads whose rows read it: the images of the floor span
    // every thread's rows.
    for (auto &r : read)
      r = 1; // now: "late"
    for (const auto &[b, e] : rc.early_rows)
      std::fill(read.begin() + (b - begin), read.begin() + (e - begin), 0);
    enum
    {
      early,
      late,
      at_rest
    };
    auto ghost_class = [&](std::size_t g) {
      const std::size_t src = list.ghost_source[g];
      if (src >= p.n_mobile)
        return p.motion[src] == Motion::wall_rotating ? late : at_rest;
      return src >= begin && src < end && !read[src - begin] ? early : late;
    };
    rc.early_ghosts.clear();
    rc.late_ghosts.clear();
    for (std::size_t g = g_begin; g < g_end;)
      {
        const int   c = ghost_class(g);
        std::size_t e = g + 1;
        while (e < g_end && ghost_class(e) == c)
          ++e;
        if (c != at_rest)
          (c == early ? rc.early_ghosts : rc.late_ghosts).push_back({g, e});
        g = e;
      }
    rc.split = split_version_;
  }

} // namespace shearband::dem
