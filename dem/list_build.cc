// The neighbour-list build as the team runs it: the serial set-up and the final
// concatenation on thread 0, the pair search split over the threads by rows.
#include <algorithm>
#include <cmath>

#include "dem/periodic_images.h"
#include "dem/system.h"

namespace shearband::dem
{

  // Every thread of the team calls this. The list is the same for any thread
  // count of the search: a row's partners are ordered by the positions alone.
  void
  System::rebuild_list(int thread, TeamBarrier &team)
  {
    if (thread == 0)
      prepare_list_build();
    team.wait();
    search_.search_rows(particles,
                        search_row(thread, team.size()),
                        search_row(thread + 1, team.size()),
                        search_.rows[thread]);
    team.wait();
    if (thread == 0)
      place_rows();
    team.wait();
    copy_rows(thread); // and their balance costs and reference positions
    team.wait();
    if (thread == 0)
      finish_list_build();
    team.wait();
  }

  void
  System::rebuild_list()
  {
    TeamBarrier solo(1);
    rebuild_list(0, solo);
  }

  void
  System::prepare_list_build()
  {
    auto &p = particles;
    set_half_skins(); // from the displacements since the last build
    wrap_periodic();
    const double cutoff = 2 * radius_max + skin;
    if (list.builds == 0 || list.steps_since_sort >= sort_interval)
      {
        sort_by_cell(p, cutoff, cell_axes_);
        list.steps_since_sort = 0;
      }
    find_ghosts(p, geometry, cutoff, list);
    attach_ghost_metadata(p, list);
    refresh_ghosts(p, list, images, 0, list.ghost_source.size());
    rank_pairs();
    search_.bin_particles(p, cutoff, cell_axes_);
    search_.rows.resize(
      std::max<std::size_t>(search_.rows.size(),
                            std::size_t(std::max(1, threads))));
  }

  // Each particle's half skin for the next list: skin / 2, or for one that
  // moved farther than skin / 6 since the last build, three times that
  // distance. A few fast particles (squeezed out between the bumps at a
  // split, rattlers) would otherwise set how often the list is rebuilt for
  // all. Capped so that a pair's cut-off a_i + h_i + a_j + h_j stays within
  // the cells' 2 a_max + skin, which the search and the ghosts cover.
  void
  System::set_half_skins()
  {
    auto        &p       = particles;
    const double base    = 0.5 * skin;
    const bool   history = list.builds > 0 && list.x_built.size() == p.n_real &&
                         p.half_skin.size() >= p.n_real;
    constexpr double growth = 3;
    // Below this squared displacement growth * |dr| < base, rounding
    // included: most particles skip the square root.
    const double below = (base / growth) * (base / growth) * (1 - 1e-12);
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      {
        double h = base;
        if (history)
          {
            const double dx = p.x[i] - list.x_built[i],
                         dy = p.y[i] - list.y_built[i],
                         dz = p.z[i] - list.z_built[i];
            const double dd = dx * dx + dy * dy + dz * dz;
            if (dd > below)
              h = std::max(base, growth * std::sqrt(dd));
          }
        p.half_skin[i] = std::min(h, radius_max + base - p.radius[i]);
      }
    std::fill(p.half_skin.begin() + p.n_mobile,
              p.half_skin.begin() + p.n_real,
              base);
  }

  // Which row takes a pair: the one of the particle with the smaller key. Glued
  // particles have no row, so they rank after every mobile one; a ghost image
  // ranks as its source (a particle's own image has its key: never a pair).
  // Frictionless, the key is the index: the threads' blocks of rows are
  // contiguous, so a pair across two blocks goes to the lower thread's row and
  // a thread reads only the particles of the threads after it, and only those
  // are read by another thread (classify_rows: late). With the id, about every
  // particle near a block boundary was read across it in both directions, and
  // each of those is cache lines moved between the cores every step. The index
  // also follows the cell order (of the last sort), so that the search can
  // skip whole runs of cells whose keys are all below a row's
  // (CellSearch::search_rows). With friction the key is the id: the tangential
  // springs live in the row of the pair, and a pair must not move to another
  // row when the particles are sorted. Depends on the positions at the builds
  // only: the same list for any thread count.
  void
  System::rank_pairs()
  {
    const auto &p   = particles;
    auto       &key = search_.key;
    key.resize(p.n_total);
    constexpr int id_bits = 48;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      key[i] = p.rotations ? p.id[i] : std::int64_t(i);
    const std::int64_t glued = std::int64_t(1) << id_bits;
    for (std::size_t k = p.n_mobile; k < p.n_real; ++k)
      key[k] = glued + p.id[k];
    for (std::size_t g = 0; g < list.ghost_source.size(); ++g)
      key[p.n_real + g] = key[list.ghost_source[g]];
  }

  // Thread t's first row in a list build of a team of `team` threads: that of
  // the last row split if it was made for this team, else equal counts. The
  // list does not depend on the team of the search (rank_pairs uses the split
  // of `threads`).
  std::size_t
  System::search_row(int t, int team) const
  {
    const std::size_t n = particles.n_mobile;
    const bool        split_known =
      row_split_.size() == std::size_t(team) + 1 && row_split_[team] == n;
    return split_known ? row_split_[t] : n * t / team;
  }

  // Where each thread's rows of the search go in the list (offsets in row
  // order).
  void
  System::place_rows()
  {
    auto &p = particles;
    list.row_start.resize(p.n_mobile + 1);
    std::size_t total = 0;
    for (auto &r : search_.rows)
      {
        r.offset = total;
        total += r.partner.size();
      }
    list.partner.resize(total);
    list.row_start[p.n_mobile] = std::uint32_t(total);
    row_cost_.resize(p.n_mobile);
    list.x_built.resize(p.n_real);
    list.y_built.resize(p.n_real);
    list.z_built.resize(p.n_real);
  }

  // Thread `thread`'s rows of the search: partners into the list, row starts,
  // the rows' balance costs and the reference positions of the skin criterion.
  void
  System::copy_rows(int thread)
  {
    auto &p = particles;
    auto &r = search_.rows[thread];
    std::copy(r.partner.begin(),
              r.partner.end(),
              list.partner.begin() + r.offset);
    // Row ends from the counts: the next thread writes the row start after our
    // last row.
    std::size_t k = r.offset;
    for (std::size_t q = 0; q < r.count.size(); ++q)
      {
        const std::size_t i = r.first + q;
        list.row_start[i]   = std::uint32_t(k);
        row_cost_[i]        = row_work(list,
                                p.radius.data(),
                                i,
                                std::uint32_t(k),
                                std::uint32_t(k + r.count[q]),
                                p.x.data(),
                                p.y.data(),
                                p.z.data());
        k += r.count[q];
      }
    const std::size_t begin = r.first, end = r.first + r.count.size();
    r.count.clear();
    r.partner.clear();
    std::copy(p.x.begin() + begin,
              p.x.begin() + end,
              list.x_built.begin() + begin);
    std::copy(p.y.begin() + begin,
              p.y.begin() + end,
              list.y_built.begin() + begin);
    std::copy(p.z.begin() + begin,
              p.z.begin() + end,
              list.z_built.begin() + begin);
  }

  void
  System::finish_list_build()
  {
    auto &p = particles;
    balance_rows();
    // The glued particles' reference positions (the mobile ones: copy_rows).
    std::copy(p.x.begin() + p.n_mobile,
              p.x.begin() + p.n_real,
              list.x_built.begin() + p.n_mobile);
    std::copy(p.y.begin() + p.n_mobile,
              p.y.begin() + p.n_real,
              list.y_built.begin() + p.n_mobile);
    std::copy(p.z.begin() + p.n_mobile,
              p.z.begin() + p.n_real,
              list.z_built.begin() + p.n_mobile);
    ++list.builds;
    list.skin = skin;
    prepare_force_buffers();
  }

  // The row split of the next steps (split_rows): equal shares, or under
  // adaptive balance shares that follow the threads' measured speed.
  void
  System::balance_rows()
  {
    share_.resize(threads, 1.0 / threads);
    if (adaptive_balance && threads > 1 &&
        thread_cost_.size() == std::size_t(threads) &&
        timing.threads.size() >= std::size_t(threads))
      {
        std::vector<double> busy(threads);
        for (int t = 0; t < threads; ++t)
          busy[t] = timing.threads[t].busy_since_balance;
        share_ = adapt_shares(share_, thread_cost_, busy);
      }
    else
      std::fill(share_.begin(), share_.end(), 1.0 / threads);
    for (auto &pt : timing.threads)
      pt.busy_since_balance = 0;
    RowSplit split = split_rows(row_cost_,
                                particles.n_mobile,
                                list.ghost_source,
                                glue_rotating_,
                                share_,
                                adaptive_balance);
    row_split_     = std::move(split.rows);
    ghost_split_   = std::move(split.ghosts);
    thread_cost_   = std::move(split.cost);
    ++split_version_;
  }

} // namespace shearband::dem
