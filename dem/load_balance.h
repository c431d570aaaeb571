// How the mobile rows are split between threads: contiguous blocks of about
// equal counted work per step. The count comes from the list build (row_work);
// the shares are equal (fixed balance) or follow each thread's measured speed
// (adaptive balance, adapt_shares).
#pragma once

#include <cstdint>
#include <vector>

#include "dem/neighbour_search.h"

namespace shearband::dem
{

  // Row i's work in a step, its list entries being [k_begin, k_end), at these
  // positions (of every particle and ghost): 1 per pair within the skin, 4 more
  // per pair in contact (the force), 2 per row (integration, the wall checks).
  double
  row_work(const NeighbourList &list,
           const double        *radius,
           std::size_t          i,
           std::uint32_t        k_begin,
           std::uint32_t        k_end,
           const double        *x,
           const double        *y,
           const double        *z);

  // The adaptive load balance's update of the threads' shares of the counted
  // work: in proportion to each thread's speed (its counted work `cost` per
  // `busy` second since the last split), half-way from the old shares so that
  // one noisy interval does not swing the split. Unchanged until every thread
  // has a measurement.
  std::vector<double>
  adapt_shares(const std::vector<double> &shares,
               const std::vector<double> &cost,
               const std::vector<double> &busy);

  struct RowSplit
  {
    std::vector<std::size_t> rows;   // thread t: rows [rows[t], rows[t+1])
    std::vector<std::size_t> ghosts; // and ghosts [ghosts[t], ghosts[t+1])
    std::vector<double>      cost;   // each thread's counted work
  };

  // Rows [0, n) in blocks whose work (row_cost, plus 1 per ghost image for the
  // thread that owns its source, plus 5 per rotating glued particle for the
  // last thread, which moves them) follows `shares` (weighted) or is equal.
  RowSplit
  split_rows(const std::vector<double>        &row_cost,
             std::size_t                       n,
             const std::vector<std::uint32_t> &ghost_source,
             std::size_t                       rotating_glued,
             const std::vector<double>        &shares,
             bool                              weighted);

} // namespace shearband::dem
