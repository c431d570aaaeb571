// The force loop: for each listed row, its pairs' contact forces and its wall
// contacts. The row's own force is summed in registers and added once; the
// reaction on each partner goes to a `Reactions` policy, which is where the
// serial and the threaded schedules differ (SerialReactions in system.cc,
// ThreadedReactions in thread_schedule.cc). The loop itself knows no threads.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "dem/contact_force.h"
#include "dem/neighbour_search.h"
#include "dem/particles.h"

namespace shearband::dem
{

  // The rows of one pass: `listed` rows, or [first, first + count).
  struct RowSet
  {
    const std::uint32_t *listed = nullptr;
    std::size_t          first  = 0;
    std::size_t          count  = 0;
    std::size_t
    operator[](std::size_t r) const
    {
      return listed ? listed[r] : first + r;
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

  // Reactions::add(j, fx, fy, fz, tx, ty, tz): the force (fx, fy, fz) of row i
  // on partner j and, with friction, the torque on j; the policy subtracts it.
  // The rows and the policy come by value, so that their members stay in
  // registers across the loop's calls (a policy keeps its state behind
  // pointers).
  template <bool Friction, class Reactions>
  void
  pair_forces(Particles           &p,
              const NeighbourList &list,
              const ForceStep     &step,
              RowSet               rows,
              Reactions            reactions,
              WorstOverlap        &overlap)
  {
    double *FX = p.fx.data(), *FY = p.fy.data(), *FZ = p.fz.data();
    double *TX             = Friction ? p.tx.data() : nullptr,
           *TY             = Friction ? p.ty.data() : nullptr,
           *TZ             = Friction ? p.tz.data() : nullptr;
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
        double            wxi = 0, wyi = 0, wzi = 0;
        bool              touched[S] = {};
        if constexpr (Friction)
          {
            wxi = p.wx[i];
            wyi = p.wy[i];
            wzi = p.wz[i];
          }

        for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1];
             ++k)
          {
            const std::uint32_t j = partner[k];
            PairGeometry        g;
            if (!touching(xi - X[j], yi - Y[j], zi - Z[j], ai + A[j], g))
              continue;
            const double nx = g.nx, ny = g.ny, nz = g.nz, delta = g.delta;
            double       ux = vxi - VX[j], uy = vyi - VY[j], uz = vzi - VZ[j];
            if constexpr (Friction)
              {
                // Contact-point velocity of i relative to j: subtract
                // (a_i w_i + a_j w_j) x n.
                const double aj = A[j];
                const double sx = ai * wxi + aj * p.wx[j],
                             sy = ai * wyi + aj * p.wy[j],
                             sz = ai * wzi + aj * p.wz[j];
                ux -= sy * nz - sz * ny;
                uy -= sz * nx - sx * nz;
                uz -= sx * ny - sy * nx;
              }
            const double vn = ux * nx + uy * ny + uz * nz;
            const double fn = normal_force(kn, gn, delta, vn);
            double       fx = fn * nx, fy = fn * ny, fz = fn * nz;
            double       tjx = 0, tjy = 0, tjz = 0; // torque on j (friction)
            const double a_small = std::min(ai, A[j]);
            if (delta > worst * a_small) // rarely divides
              {
                worst   = delta / a_small;
                worst_i = i;
                worst_j = p.id[j];
              }

            if constexpr (Friction)
              {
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
                const double cx = ny * t.fz - nz * t.fy,
                             cy = nz * t.fx - nx * t.fz,
                             cz = nx * t.fy - ny * t.fx;
                txi -= ai * cx;
                tyi -= ai * cy;
                tzi -= ai * cz;
                tjx = A[j] * cx;
                tjy = A[j] * cy;
                tjz = A[j] * cz;
              }
            fxi += fx;
            fyi += fy;
            fzi += fz;
            reactions.add(j, fx, fy, fz, tjx, tjy, tjz);
          }

        for_each_wall(walls,
                      xi,
                      yi,
                      zi,
                      ai,
                      [&](double       delta,
                          double       nx,
                          double       ny,
                          double       nz,
                          std::int64_t wall) {
                        if (delta <= 0)
                          return;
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

        FX[i] += fxi;
        FY[i] += fyi;
        FZ[i] += fzi;
        if constexpr (Friction)
          {
            TX[i] += txi;
            TY[i] += tyi;
            TZ[i] += tzi;
            for (int s = 0; s < S; ++s)
              if (!touched[s]) // contact opened: spring gone
                p.spring_partner[i * S + s] = -1;
          }
      }
    overlap = {worst, worst_i, worst_j};
  }

} // namespace shearband::dem
