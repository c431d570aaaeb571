// The neighbour list and its cell search: a half list in compressed rows, one
// row per mobile particle, holding every partner within the sum of the radii
// plus the two particles' half skins (Particles::half_skin). Which row of a
// pair takes it is decided by a key per particle (the caller's:
// System::rank_pairs). A row holds the partners touching at the build first,
// then the others, each part sorted: the list depends on the positions alone,
// not on the cell layout.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "dem/particles.h"

namespace shearband::dem
{

  struct NeighbourList
  {
    std::vector<std::uint32_t> row_start; // n_mobile + 1
    // indices into the particle arrays (incl. ghosts)
    std::vector<std::uint32_t> partner;
    std::vector<std::uint32_t> ghost_source; // per ghost: the real particle
    std::vector<std::uint8_t>  ghost_image;  // per ghost: its image transform
    // real positions at the last build
    std::vector<double> x_built, y_built, z_built;
    // the skin of the last build, which the rebuild criterion must use (a run
    // resumed with another dem/skin keeps the checkpoint's list until then)
    double    skin             = 0;
    long long builds           = 0;
    long long steps_since_sort = 0;
  };

  // Mobile particles reordered by cell (every per-particle array and the
  // springs), so that neighbours are near in memory. `axes`: the cell order's
  // axes, fastest first.
  void
  sort_by_cell(Particles &p, double cell_size, const std::array<int, 3> &axes);

  // The cell index of one list build, and each thread's rows of the search.
  struct CellSearch
  {
    int                        nx = 1, ny = 1, nz = 1;
    std::vector<int>           cell;
    std::vector<std::uint32_t> start, order;
    // per particle: which of a pair's rows takes it (the smaller key's)
    std::vector<std::int64_t> key;
    // Positions, radii and keys in cell order (order[s]'s at s): the search
    // reads its candidates from contiguous memory.
    std::vector<double>       cell_x, cell_y, cell_z, cell_radius;
    std::vector<std::int64_t> cell_key;
    std::vector<std::int64_t> cell_key_max; // per cell (-1 if empty)
    struct alignas(64) Rows
    {
      std::size_t first  = 0; // first row
      std::size_t offset = 0; // where its partners go in the list
      std::vector<std::uint32_t> count, partner;
      std::vector<std::uint32_t> candidates; // one row's, the search's scratch
    };
    std::vector<Rows> rows;

    // Bins every particle (ghosts included) into cells of `cell_size`; `key`
    // must be set.
    void
    bin_particles(const Particles          &p,
                  double                    cell_size,
                  const std::array<int, 3> &axes);
    // The partners of rows [begin, end), in the list's order, into `out`;
    // `key` must be set.
    void
    search_rows(const Particles &p,
                std::size_t      begin,
                std::size_t      end,
                Rows            &out) const;
  };

} // namespace shearband::dem
