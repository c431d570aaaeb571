#include "dem/load_balance.h"

#include <algorithm>
#include <numeric>

namespace shearband::dem
{

  double
  row_work(const NeighbourList &list,
           const double        *radius,
           std::size_t          i,
           std::uint32_t        k_begin,
           std::uint32_t        k_end,
           const double        *x,
           const double        *y,
           const double        *z)
  {
    constexpr double pair_cost = 1, contact_cost = 4, row_cost = 2;
    double           c = row_cost;
    for (std::uint32_t k = k_begin; k < k_end; ++k)
      {
        const std::uint32_t j = list.partner[k];
        const double rx = x[i] - x[j], ry = y[i] - y[j], rz = z[i] - z[j],
                     sum = radius[i] + radius[j];
        c += pair_cost +
             (rx * rx + ry * ry + rz * rz < sum * sum ? contact_cost : 0);
      }
    return c;
  }

  std::vector<double>
  adapt_shares(const std::vector<double> &shares,
               const std::vector<double> &cost,
               const std::vector<double> &busy)
  {
    const std::size_t n = shares.size();
    if (cost.size() != n || busy.size() != n || n == 0)
      return shares;
    std::vector<double> speed(n);
    double              sum = 0;
    for (std::size_t t = 0; t < n; ++t)
      {
        if (!(busy[t] > 0 && cost[t] > 0))
          return shares; // nothing measured yet
        speed[t] = cost[t] / busy[t];
        sum += speed[t];
      }
    std::vector<double> out(n);
    for (std::size_t t = 0; t < n; ++t)
      out[t] = 0.5 * shares[t] + 0.5 * speed[t] / sum;
    return out;
  }

  // Both meetings of a step are split (System::advance), so the sum of
  // integration and forces per thread is what must be equal; the weights of
  // ghosts and glued particles come from per-thread timings
  // (bench/notes/2026-12-17-dem-threads.md): counting pairs alone leaves the
  // thread with the bottom of the packing, denser and more compressed, more
  // work. Depends only on the positions at the build: the same split in every
  // run.
  RowSplit
  split_rows(const std::vector<double>        &row_cost,
             std::size_t                       n,
             const std::vector<std::uint32_t> &ghost_source,
             std::size_t                       rotating_glued,
             const std::vector<double>        &shares,
             bool                              weighted)
  {
    constexpr double ghost_cost = 1, glue_cost = 5;
    const int        threads = int(shares.size());
    // cost[i + 1]: row i's own, then the prefix sums
    std::vector<double> cost(n + 1, 0.0);
    std::copy(row_cost.begin(), row_cost.begin() + n, cost.begin() + 1);
    double last_thread_extra = 0;
    for (const std::uint32_t src : ghost_source)
      (src < n ? cost[src + 1] : last_thread_extra) += ghost_cost;
    last_thread_extra += glue_cost * double(rotating_glued);
    std::partial_sum(cost.begin(), cost.end(), cost.begin());
    const double total = cost[n] + last_thread_extra;

    RowSplit split;
    split.rows.assign(threads + 1, n);
    split.rows[0]      = 0;
    std::size_t i      = 0;
    double      before = 0; // the shares of threads before t
    for (int t = 1; t < threads; ++t)
      {
        before += shares[t - 1];
        const double target = weighted ? total * before : total * t / threads;
        while (i < n && cost[i] < target)
          ++i;
        split.rows[t] = i;
      }
    split.cost.resize(threads);
    for (int t = 0; t < threads; ++t)
      split.cost[t] = cost[split.rows[t + 1]] - cost[split.rows[t]];
    split.cost[threads - 1] += last_thread_extra;
    // Ghosts are listed in the order of their sources (find_ghosts scans the
    // real particles in order): each thread refreshes the images of its own
    // rows, whose positions it has just written. Images of glued particles go
    // to the last thread.
    split.ghosts.assign(threads + 1, ghost_source.size());
    split.ghosts[0] = 0;
    for (int t = 1; t < threads; ++t)
      split.ghosts[t] =
        std::size_t(std::lower_bound(ghost_source.begin(),
                                     ghost_source.end(),
                                     std::uint32_t(split.rows[t])) -
                    ghost_source.begin());
    return split;
  }

} // namespace shearband::dem
