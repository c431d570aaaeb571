// The force loop: for each listed row, its pairs' contact forces and its wall
// contacts. The row's own force is summed in registers and added once; the
// reaction on each partner goes to a `Reactions` policy, which is where the
// serial and the threaded schedules differ (SerialReactions in system.cc,
// ThreadedReactions in thread_schedule.cc). The loop itself knows no threads.
// Two kernels: the frictionless one in blocks of rows (frictionless_forces),
// and the frictional one, pair by pair with the tangential springs.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dem/contact_force.h"
#include "dem/neighbour_search.h"
#include "dem/particles.h"

#if defined(__AVX__)
#  include <immintrin.h>
#endif

namespace shearband::dem
{

  // The rows of one pass: [first, first + count) or `listed` ones. Two types,
  // not one with a branch in every row's index: each kernel is instantiated
  // for both, and a range's rows cost no load.
  struct RowRange
  {
    std::size_t first = 0;
    std::size_t count = 0;
    std::size_t
    operator[](std::size_t r) const
    {
      return first + r;
    }
  };

  struct RowList
  {
    const std::uint32_t *listed = nullptr;
    std::size_t          count  = 0;
    std::size_t
    operator[](std::size_t r) const
    {
      return listed[r];
    }
  };

  // The largest overlap of a pass, as a fraction of the smaller radius, and
  // where: partner id, a WallId, or slot_overflow (too many frictional
  // contacts for the spring slots; worst = inf).
  struct WorstOverlap
  {
    static constexpr std::int64_t slot_overflow = -100;
    double                        worst         = 0;
    std::size_t                   i             = 0;
    std::int64_t                  j             = 0;
  };

  struct ForceStep
  {
    ContactParameters law;
    Walls             walls;
    double            dt = 0;
  };

  // The square roots and divisions of the contact normals are what bound the
  // frictionless pass (the divider's throughput, not the memory), so a block
  // of rows goes in three sweeps: the contact test, which lists the touching
  // pairs; d = sqrt(d2) and 1 / d for the whole list in vector lanes; the
  // forces, row by row in the list's order. Each value is computed by the
  // same operations as in one sweep, so the bits do not depend on the
  // blocking, nor on the vector width.
  namespace block_detail
  {
    constexpr std::size_t block_pairs = 512, block_rows = 128;

    inline void
    distances(const double *d2, double *d, double *inv_d, std::size_t n)
    {
      std::size_t m = 0;
#if defined(__AVX512F__)
      const __m512d one = _mm512_set1_pd(1.0);
      for (; m + 8 <= n; m += 8)
        {
          // (the masked form: GCC 12 warns of _mm512_sqrt_pd's undefined
          // source operand)
          const __m512d v =
            _mm512_maskz_sqrt_pd(__mmask8(0xff), _mm512_loadu_pd(d2 + m));
          _mm512_storeu_pd(d + m, v);
          _mm512_storeu_pd(inv_d + m, _mm512_div_pd(one, v));
        }
#elif defined(__AVX__)
      const __m256d one = _mm256_set1_pd(1.0);
      for (; m + 4 <= n; m += 4)
        {
          const __m256d v = _mm256_sqrt_pd(_mm256_loadu_pd(d2 + m));
          _mm256_storeu_pd(d + m, v);
          _mm256_storeu_pd(inv_d + m, _mm256_div_pd(one, v));
        }
#endif
      for (; m < n; ++m)
        {
          d[m]     = std::sqrt(d2[m]);
          inv_d[m] = 1.0 / d[m];
        }
    }
  } // namespace block_detail

  // The normal force of row i on partner j at distance dj (1 / dj given):
  // into the row's sums and, reversed, to j.
  template <class Reactions>
  [[gnu::always_inline]] inline void
  frictionless_pair(const Particles &p,
                    std::size_t      i,
                    double           xi,
                    double           yi,
                    double           zi,
                    double           ai,
                    double           vxi,
                    double           vyi,
                    double           vzi,
                    std::uint32_t    j,
                    double           dj,
                    double           inv_dj,
                    double           kn,
                    double           gn,
                    double          &fxi,
                    double          &fyi,
                    double          &fzi,
                    Reactions       &reactions,
                    double          &worst,
                    std::size_t     &worst_i,
                    std::int64_t    &worst_j)
  {
    const double rx = xi - p.x[j], ry = yi - p.y[j], rz = zi - p.z[j];
    const double nx = rx * inv_dj, ny = ry * inv_dj, nz = rz * inv_dj;
    const double aj    = p.radius[j];
    const double delta = (ai + aj) - dj;
    const double ux = vxi - p.vx[j], uy = vyi - p.vy[j], uz = vzi - p.vz[j];
    const double vn = ux * nx + uy * ny + uz * nz;
    const double fn = normal_force(kn, gn, delta, vn);
    const double fx = fn * nx, fy = fn * ny, fz = fn * nz;
    const double a_small = std::min(ai, aj);
    if (delta > worst * a_small) // rarely divides
      {
        worst   = delta / a_small;
        worst_i = i;
        worst_j = p.id[j];
      }
    fxi += fx;
    fyi += fy;
    fzi += fz;
    reactions.add(j, fx, fy, fz, 0.0, 0.0, 0.0);
  }

  // The normal forces of the walls that row i touches: into the row's sums.
  [[gnu::always_inline]] inline void
  wall_forces(const Walls  &walls,
              double        kn,
              double        gn,
              std::size_t   i,
              double        xi,
              double        yi,
              double        zi,
              double        ai,
              double        vxi,
              double        vyi,
              double        vzi,
              double       &fxi,
              double       &fyi,
              double       &fzi,
              double       &worst,
              std::size_t  &worst_i,
              std::int64_t &worst_j)
  {
    for_each_wall(
      walls,
      xi,
      yi,
      zi,
      ai,
      [&](double delta, double nx, double ny, double nz, std::int64_t wall) {
        const double vn = vxi * nx + vyi * ny + vzi * nz;
        const double fn = normal_force(kn, gn, delta, vn);
        fxi += fn * nx;
        fyi += fn * ny;
        fzi += fn * nz;
        if (delta > worst * ai)
          {
            worst   = delta / ai;
            worst_i = i;
            worst_j = wall;
          }
      });
  }

  template <class Rows, class Reactions>
  void
  frictionless_forces(Particles           &p,
                      const NeighbourList &list,
                      const ForceStep     &step,
                      Rows                 rows,
                      Reactions            reactions,
                      WorstOverlap        &overlap)
  {
    using namespace block_detail;
    double              *FX = p.fx.data(), *FY = p.fy.data(), *FZ = p.fz.data();
    const double        *X = p.x.data(), *Y = p.y.data(), *Z = p.z.data();
    const double        *VX = p.vx.data(), *VY = p.vy.data(), *VZ = p.vz.data();
    const double        *A       = p.radius.data();
    const std::uint32_t *partner = list.partner.data();
    const std::uint32_t *start   = list.row_start.data();
    const double         kn = step.law.kn, gn = step.law.gamma_n;
    const Walls          walls   = step.walls;
    double               worst   = overlap.worst;
    std::size_t          worst_i = overlap.i;
    std::int64_t         worst_j = overlap.j;
    // On the stack, so that the compiler sees that no force store aliases
    // them.
    alignas(64) double d2[block_pairs], d[block_pairs], inv_d[block_pairs];
    std::uint32_t      js[block_pairs];
    std::uint32_t      ends[block_rows]; // per row of the block: its end in js

    auto walls_and_sum = [&](std::size_t i,
                             double      xi,
                             double      yi,
                             double      zi,
                             double      ai,
                             double      vxi,
                             double      vyi,
                             double      vzi,
                             double      fxi,
                             double      fyi,
                             double      fzi) {
      wall_forces(walls,
                  kn,
                  gn,
                  i,
                  xi,
                  yi,
                  zi,
                  ai,
                  vxi,
                  vyi,
                  vzi,
                  fxi,
                  fyi,
                  fzi,
                  worst,
                  worst_i,
                  worst_j);
      FX[i] += fxi;
      FY[i] += fyi;
      FZ[i] += fzi;
    };

    bool sparse = false;
    for (std::size_t r0 = 0; r0 < rows.count;)
      {
        // A row longer than a block goes alone, pair by pair.
        if (const std::size_t i = rows[r0];
            start[i + 1] - start[i] > block_pairs)
          {
            const double xi = X[i], yi = Y[i], zi = Z[i], ai = A[i];
            double       fxi = 0, fyi = 0, fzi = 0;
            for (std::uint32_t k = start[i]; k < start[i + 1]; ++k)
              {
                const std::uint32_t j = partner[k];
                PairGeometry        g;
                if (touching(xi - X[j], yi - Y[j], zi - Z[j], ai + A[j], g))
                  frictionless_pair(p,
                                    i,
                                    xi,
                                    yi,
                                    zi,
                                    ai,
                                    VX[i],
                                    VY[i],
                                    VZ[i],
                                    j,
                                    g.d,
                                    1.0 / g.d,
                                    kn,
                                    gn,
                                    fxi,
                                    fyi,
                                    fzi,
                                    reactions,
                                    worst,
                                    worst_i,
                                    worst_j);
              }
            walls_and_sum(
              i, xi, yi, zi, ai, VX[i], VY[i], VZ[i], fxi, fyi, fzi);
            ++r0;
            continue;
          }
        // The block: whole rows while their partners fit.
        std::size_t r1 = r0, n = 0, m = 0;
        for (; r1 < rows.count && r1 - r0 < block_rows; ++r1)
          {
            const std::size_t i = rows[r1];
            const std::size_t c = start[i + 1] - start[i];
            if (m + c > block_pairs)
              break;
            m += c;
            const double xi = X[i], yi = Y[i], zi = Z[i], ai = A[i];
            for (std::uint32_t k = start[i]; k < start[i + 1]; ++k)
              {
                const std::uint32_t j = partner[k];
                const double rx = xi - X[j], ry = yi - Y[j], rz = zi - Z[j],
                             sum   = ai + A[j];
                const double dd    = rx * rx + ry * ry + rz * rz;
                const bool   touch = !(dd >= sum * sum); // touching()
                if (sparse)
                  {
                    if (touch)
                      {
                        js[n] = j;
                        d2[n] = dd;
                        ++n;
                      }
                  }
                else
                  {
                    js[n] = j;
                    d2[n] = dd;
                    n += touch;
                  }
              }
            ends[r1 - r0] = std::uint32_t(n);
          }
        distances(d2, d, inv_d, n);
        // Where most listed pairs touch, the test's outcome is a coin toss
        // and the list is written without a branch; where few do (a loose
        // packing), the branch is cheaper. The next block follows this one.
        sparse = 2 * n < m;

        for (std::size_t r = r0, q = 0; r < r1; ++r)
          {
            const std::size_t i  = rows[r];
            const double      xi = X[i], yi = Y[i], zi = Z[i], ai = A[i];
            const double      vxi = VX[i], vyi = VY[i], vzi = VZ[i];
            double            fxi = 0, fyi = 0, fzi = 0;
            for (; q < ends[r - r0]; ++q)
              frictionless_pair(p,
                                i,
                                xi,
                                yi,
                                zi,
                                ai,
                                vxi,
                                vyi,
                                vzi,
                                js[q],
                                d[q],
                                inv_d[q],
                                kn,
                                gn,
                                fxi,
                                fyi,
                                fzi,
                                reactions,
                                worst,
                                worst_i,
                                worst_j);
            walls_and_sum(i, xi, yi, zi, ai, vxi, vyi, vzi, fxi, fyi, fzi);
          }
        r0 = r1;
      }
    overlap = {worst, worst_i, worst_j};
  }

  // The frictional kernel, pair by pair: the normal force, the tangential
  // spring of the pair's slot, and the torques.
  template <class Rows, class Reactions>
  void
  frictional_forces(Particles           &p,
                    const NeighbourList &list,
                    const ForceStep     &step,
                    Rows                 rows,
                    Reactions            reactions,
                    WorstOverlap        &overlap)
  {
    double              *FX = p.fx.data(), *FY = p.fy.data(), *FZ = p.fz.data();
    double              *TX = p.tx.data(), *TY = p.ty.data(), *TZ = p.tz.data();
    const double        *X = p.x.data(), *Y = p.y.data(), *Z = p.z.data();
    const double        *VX = p.vx.data(), *VY = p.vy.data(), *VZ = p.vz.data();
    const double        *A       = p.radius.data();
    const std::uint32_t *partner = list.partner.data();
    const double         kn = step.law.kn, gn = step.law.gamma_n;
    const double         kt = step.law.kt, gt = step.law.gamma_t,
                 mu = step.law.friction, h = step.dt;
    const Walls   walls   = step.walls;
    constexpr int S       = Particles::spring_slots;
    double        worst   = overlap.worst;
    std::size_t   worst_i = overlap.i;
    std::int64_t  worst_j = overlap.j;

    for (std::size_t r = 0; r < rows.count; ++r)
      {
        const std::size_t i  = rows[r];
        const double      xi = X[i], yi = Y[i], zi = Z[i], ai = A[i];
        const double      vxi = VX[i], vyi = VY[i], vzi = VZ[i];
        double            fxi = 0, fyi = 0, fzi = 0, txi = 0, tyi = 0, tzi = 0;
        const double      wxi = p.wx[i], wyi = p.wy[i], wzi = p.wz[i];
        bool              touched[S] = {};

        for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1];
             ++k)
          {
            const std::uint32_t j = partner[k];
            PairGeometry        g;
            if (!touching(xi - X[j], yi - Y[j], zi - Z[j], ai + A[j], g))
              continue;
            const double nx = g.nx, ny = g.ny, nz = g.nz, delta = g.delta;
            double       ux = vxi - VX[j], uy = vyi - VY[j], uz = vzi - VZ[j];
            // Contact-point velocity of i relative to j: subtract
            // (a_i w_i + a_j w_j) x n.
            const double aj = A[j];
            const double sx = ai * wxi + aj * p.wx[j],
                         sy = ai * wyi + aj * p.wy[j],
                         sz = ai * wzi + aj * p.wz[j];
            ux -= sy * nz - sz * ny;
            uy -= sz * nx - sx * nz;
            uz -= sx * ny - sy * nx;
            const double vn = ux * nx + uy * ny + uz * nz;
            const double fn = normal_force(kn, gn, delta, vn);
            double       fx = fn * nx, fy = fn * ny, fz = fn * nz;
            const double a_small = std::min(ai, A[j]);
            if (delta > worst * a_small) // rarely divides
              {
                worst   = delta / a_small;
                worst_i = i;
                worst_j = p.id[j];
              }

            const double vtx = ux - vn * nx, vty = uy - vn * ny,
                         vtz              = uz - vn * nz;
            const std::int64_t partner_id = p.id[j];
            int                slot = -1, free_slot = -1;
            for (int s = 0; s < S; ++s)
              {
                const std::int64_t q = p.spring_partner[i * S + s];
                if (q == partner_id)
                  {
                    slot = s;
                    break;
                  }
                if (q < 0 && free_slot < 0)
                  free_slot = s;
              }
            if (slot < 0)
              {
                if (free_slot < 0)
                  {
                    worst   = INFINITY;
                    worst_i = i;
                    worst_j = WorstOverlap::slot_overflow;
                    continue;
                  }
                slot                           = free_slot;
                p.spring_partner[i * S + slot] = partner_id;
                p.spring_x[i * S + slot]       = 0;
                p.spring_y[i * S + slot]       = 0;
                p.spring_z[i * S + slot]       = 0;
              }
            touched[slot]      = true;
            const Tangential t = tangential_force(kt,
                                                  gt,
                                                  mu,
                                                  fn,
                                                  h,
                                                  nx,
                                                  ny,
                                                  nz,
                                                  vtx,
                                                  vty,
                                                  vtz,
                                                  p.spring_x[i * S + slot],
                                                  p.spring_y[i * S + slot],
                                                  p.spring_z[i * S + slot]);
            fx += t.fx;
            fy += t.fy;
            fz += t.fz;
            // Torque on each sphere: (-a n) x f_t.
            const double cx = ny * t.fz - nz * t.fy, cy = nz * t.fx - nx * t.fz,
                         cz = nx * t.fy - ny * t.fx;
            txi -= ai * cx;
            tyi -= ai * cy;
            tzi -= ai * cz;
            const double tjx = aj * cx, tjy = aj * cy, tjz = aj * cz;
            fxi += fx;
            fyi += fy;
            fzi += fz;
            reactions.add(j, fx, fy, fz, tjx, tjy, tjz);
          }

        wall_forces(walls,
                    kn,
                    gn,
                    i,
                    xi,
                    yi,
                    zi,
                    ai,
                    vxi,
                    vyi,
                    vzi,
                    fxi,
                    fyi,
                    fzi,
                    worst,
                    worst_i,
                    worst_j);

        FX[i] += fxi;
        FY[i] += fyi;
        FZ[i] += fzi;
        TX[i] += txi;
        TY[i] += tyi;
        TZ[i] += tzi;
        for (int s = 0; s < S; ++s)
          if (!touched[s]) // contact opened: spring gone
            p.spring_partner[i * S + s] = -1;
      }
    overlap = {worst, worst_i, worst_j};
  }

  // Reactions::add(j, fx, fy, fz, tx, ty, tz): the force (fx, fy, fz) of row i
  // on partner j and, with friction, the torque on j; the policy subtracts it.
  // The rows and the policy come by value, so that their members stay in
  // registers across the loop's calls (a policy keeps its state behind
  // pointers).
  template <bool Friction, class Rows, class Reactions>
  void
  pair_forces(Particles           &p,
              const NeighbourList &list,
              const ForceStep     &step,
              Rows                 rows,
              Reactions            reactions,
              WorstOverlap        &overlap)
  {
    if constexpr (Friction)
      frictional_forces(p, list, step, rows, reactions, overlap);
    else
      frictionless_forces(p, list, step, rows, reactions, overlap);
  }

} // namespace shearband::dem
