#include "dem/neighbour_search.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#if defined(__AVX512F__) && defined(__AVX512VL__)
#  include <immintrin.h>
#endif

namespace shearband::dem
{

  namespace
  {

    // Uniform cells of edge >= the largest interaction range, over a box that
    // holds the real particles plus one margin; positions outside are clamped
    // to the edge cells (only ghosts that can touch no real particle end up
    // there). The cell index runs fastest along axes[0] and slowest along
    // axes[2]: sorted particles, and so the threads' blocks of rows, are
    // layered along axes[2].
    struct CellGrid
    {
      double origin[3] = {0, 0, 0}, inv_size = 1;
      int    axes[3] = {0, 1, 2};
      int    n[3]    = {1, 1, 1}; // cells along axes[0], axes[1], axes[2]

      CellGrid(const Particles          &p,
               double                    cell_size,
               double                    margin,
               const std::array<int, 3> &order)
      {
        double lo[3] = {INFINITY, INFINITY, INFINITY},
               hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (std::size_t i = 0; i < p.n_real; ++i)
          {
            lo[0] = std::min(lo[0], p.x[i]);
            hi[0] = std::max(hi[0], p.x[i]);
            lo[1] = std::min(lo[1], p.y[i]);
            hi[1] = std::max(hi[1], p.y[i]);
            lo[2] = std::min(lo[2], p.z[i]);
            hi[2] = std::max(hi[2], p.z[i]);
          }
        inv_size = 1.0 / cell_size;
        for (int a = 0; a < 3; ++a)
          {
            axes[a]     = order[a];
            const int c = order[a];
            origin[a]   = lo[c] - margin;
            n[a] =
              std::max(1, int((hi[c] + margin - origin[a]) * inv_size) + 1);
          }
      }
      int
      coord(double v, int a) const
      {
        return std::clamp(int((v - origin[a]) * inv_size), 0, n[a] - 1);
      }
      int
      cell_of(double x, double y, double z) const
      {
        const double r[3] = {x, y, z};
        return (coord(r[axes[2]], 2) * n[1] + coord(r[axes[1]], 1)) * n[0] +
               coord(r[axes[0]], 0);
      }
      int
      count() const
      {
        return n[0] * n[1] * n[2];
      }
    };

    // Counting sort of indices [0, n) by cell: start[c]..start[c+1] lists c.
    void
    bin(const CellGrid             &grid,
        const Particles            &p,
        std::size_t                 n,
        std::vector<int>           &cell,
        std::vector<std::uint32_t> &start,
        std::vector<std::uint32_t> &order)
    {
      cell.resize(n);
      start.assign(grid.count() + 1, 0);
      for (std::size_t i = 0; i < n; ++i)
        {
          cell[i] = grid.cell_of(p.x[i], p.y[i], p.z[i]);
          ++start[cell[i] + 1];
        }
      std::partial_sum(start.begin(), start.end(), start.begin());
      order.resize(n);
      std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i)
        order[fill[cell[i]]++] = std::uint32_t(i);
    }

    template <class T>
    void
    permute(std::vector<T>                   &v,
            const std::vector<std::uint32_t> &order,
            std::size_t                       n,
            std::size_t                       stride = 1)
    {
      if (v.empty())
        return;
      std::vector<T> tmp(v.begin(), v.begin() + n * stride);
      for (std::size_t k = 0; k < n; ++k)
        for (std::size_t s = 0; s < stride; ++s)
          v[k * stride + s] = tmp[order[k] * stride + s];
    }

  } // namespace

  void
  sort_by_cell(Particles &p, double cell_size, const std::array<int, 3> &axes)
  {
    CellGrid                   grid(p, cell_size, cell_size, axes);
    std::vector<int>           cell;
    std::vector<std::uint32_t> start, order;
    bin(grid, p, p.n_mobile, cell, start, order);
    const std::size_t n = p.n_mobile;
    for (auto *v : {&p.x,
                    &p.y,
                    &p.z,
                    &p.vx,
                    &p.vy,
                    &p.vz,
                    &p.fx,
                    &p.fy,
                    &p.fz,
                    &p.radius,
                    &p.inv_mass,
                    &p.inv_inertia,
                    &p.half_skin})
      permute(*v, order, n);
    if (p.rotations)
      {
        for (auto *v : {&p.wx, &p.wy, &p.wz, &p.tx, &p.ty, &p.tz})
          permute(*v, order, n);
        permute(p.spring_partner, order, n, Particles::spring_slots);
        permute(p.spring_x, order, n, Particles::spring_slots);
        permute(p.spring_y, order, n, Particles::spring_slots);
        permute(p.spring_z, order, n, Particles::spring_slots);
      }
    permute(p.id, order, n);
    permute(p.motion, order, n);
  }

  void
  CellSearch::bin_particles(const Particles          &p,
                            double                    cell_size,
                            const std::array<int, 3> &axes)
  {
    const CellGrid grid(p, cell_size, cell_size, axes);
    nx = grid.n[0];
    ny = grid.n[1];
    nz = grid.n[2];
    bin(grid, p, p.n_total, cell, start, order);
    const std::size_t n = order.size();
    cell_x.resize(n);
    cell_y.resize(n);
    cell_z.resize(n);
    cell_radius.resize(n);
    cell_key.resize(n);
    cell_key_max.assign(start.size() - 1, -1);
    for (std::size_t c = 0; c + 1 < start.size(); ++c)
      for (std::uint32_t s = start[c]; s < start[c + 1]; ++s)
        cell_key_max[c] = std::max(cell_key_max[c], key[order[s]]);
    for (std::size_t s = 0; s < n; ++s)
      {
        const std::uint32_t j = order[s];
        cell_x[s]             = p.x[j];
        cell_y[s]             = p.y[j];
        cell_z[s]             = p.z[j];
        cell_radius[s]        = p.radius[j] + p.half_skin[j];
        cell_key[s]           = key[j];
      }
  }

  void
  CellSearch::search_rows(const Particles &p,
                          std::size_t      begin,
                          std::size_t      end,
                          Rows            &out) const
  {
    out.first = begin;
    out.count.assign(end - begin, 0);
    out.partner.clear();
    const int            nx = this->nx, ny = this->ny, nz = this->nz;
    const int           *cell_of = cell.data();
    const std::uint32_t *first   = start.data();
    const std::uint32_t *sorted  = order.data();
    const double        *X = p.x.data(), *Y = p.y.data(), *Z = p.z.data(),
                 *A  = p.radius.data();
    const double *CX = cell_x.data(), *CY = cell_y.data(), *CZ = cell_z.data(),
                 *CA          = cell_radius.data();
    const std::int64_t *CK    = cell_key.data();
    const std::int64_t *K     = key.data();
    const std::int64_t *KM    = cell_key_max.data();
    auto               &found = out.candidates;
    for (std::size_t i = begin; i < end; ++i)
      {
        const int    ci = cell_of[i];
        const int    cx = ci % nx, cy = (ci / nx) % ny, cz = ci / (nx * ny);
        const double xi = X[i], yi = Y[i], zi = Z[i],
                     reach       = A[i] + p.half_skin[i];
        const std::int64_t key_i = K[i];
        // The 3 x 3 runs of cells (the three cells along the grid's fastest
        // axis are contiguous in `order`), but those whose keys are all below
        // the row's.
        std::uint32_t run_begin[9], run_end[9];
        int           runs       = 0;
        std::size_t   candidates = 0;
        for (int z = std::max(0, cz - 1); z <= std::min(nz - 1, cz + 1); ++z)
          for (int y = std::max(0, cy - 1); y <= std::min(ny - 1, cy + 1); ++y)
            {
              const int row = (z * ny + y) * nx, lo = row + std::max(0, cx - 1),
                        hi     = row + std::min(nx - 1, cx + 1);
              std::int64_t top = -1;
              for (int c = lo; c <= hi; ++c)
                top = std::max(top, KM[c]);
              if (top <= key_i)
                continue;
              run_begin[runs] = first[lo];
              run_end[runs]   = first[hi + 1];
              candidates += run_end[runs] - run_begin[runs];
              ++runs;
            }
        if (found.size() < candidates + 8)
          found.resize(2 * candidates + 8);
        // Branch-free: the key test is a coin toss in cell order, so a branch
        // on it is mispredicted every other candidate.
        std::uint32_t *hit = found.data();
        std::size_t    n   = 0;
        for (int q = 0; q < runs; ++q)
          {
            std::uint32_t s = run_begin[q];
#if defined(__AVX512F__) && defined(__AVX512VL__)
            // Eight candidates at a time, the same arithmetic in the same
            // order as the scalar loop, the kept indices packed in a register
            // (a compressing store to memory is slow on some CPUs).
            const __m512d xv = _mm512_set1_pd(xi), yv = _mm512_set1_pd(yi),
                          zv = _mm512_set1_pd(zi), rv = _mm512_set1_pd(reach);
            const __m512i kv = _mm512_set1_epi64(key_i);
            for (; s + 8 <= run_end[q]; s += 8)
              {
                const __m512d rx = _mm512_sub_pd(xv, _mm512_loadu_pd(CX + s)),
                              ry = _mm512_sub_pd(yv, _mm512_loadu_pd(CY + s)),
                              rz = _mm512_sub_pd(zv, _mm512_loadu_pd(CZ + s));
                const __m512d d2 =
                  _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(rx, rx),
                                              _mm512_mul_pd(ry, ry)),
                                _mm512_mul_pd(rz, rz));
                const __m512d range =
                  _mm512_add_pd(rv, _mm512_loadu_pd(CA + s));
                const __mmask8 keep =
                  _mm512_cmpgt_epi64_mask(_mm512_loadu_si512(CK + s), kv) &
                  _mm512_cmp_pd_mask(d2,
                                     _mm512_mul_pd(range, range),
                                     _CMP_LT_OQ);
                const __m256i index = _mm256_loadu_si256(
                  reinterpret_cast<const __m256i *>(sorted + s));
                _mm256_storeu_si256(reinterpret_cast<__m256i *>(hit + n),
                                    _mm256_maskz_compress_epi32(keep, index));
                n += std::size_t(__builtin_popcount(keep));
              }
#endif
            for (; s < run_end[q]; ++s)
              {
                // each pair once, in the smaller key's row (j = i too)
                const double rx = xi - CX[s], ry = yi - CY[s], rz = zi - CZ[s];
                const double range = reach + CA[s];
                const bool   keep  = (CK[s] > key_i) &
                                  (rx * rx + ry * ry + rz * rz < range * range);
                hit[n] = sorted[s];
                n += keep;
              }
          }
        // The partners touching at the build first, then the others, each
        // part sorted: the force pass's contact test is then nearly always
        // true, then nearly always false, in each row, instead of a coin toss
        // per pair; and the sum order does not depend on the cells.
        std::sort(hit, hit + n);
        const std::size_t row_begin = out.partner.size();
        out.partner.resize(row_begin + n);
        std::uint32_t *touching = out.partner.data() + row_begin,
                      *apart    = touching + n;
        for (std::size_t k = n; k-- > 0;)
          {
            const std::uint32_t j  = hit[k];
            const double        rx = xi - X[j], ry = yi - Y[j], rz = zi - Z[j];
            const double        contact = A[i] + A[j];
            if (rx * rx + ry * ry + rz * rz < contact * contact)
              *touching++ = j;
            else
              *--apart = j;
          }
        std::reverse(out.partner.data() + row_begin, touching);
        out.count[i - begin] = std::uint32_t(n);
      }
  }

} // namespace shearband::dem
