// Velocity Verlet on plain arrays: the half kicks and the drift of a range of
// mobile particles. One loop for every case; the settling speed cap is a
// policy, so the uncapped loop has no branch and vectorises.
#pragma once

#include <cmath>
#include <cstddef>

#include "dem/particles.h"

namespace shearband::dem
{

  // Gentle settling: mobile speeds are capped at `limit` after each half kick.
  struct SpeedCap
  {
    double limit;
    void
    apply(double &vx, double &vy, double &vz) const
    {
      const double v2 = vx * vx + vy * vy + vz * vz;
      if (v2 > limit * limit)
        {
          const double scale = limit / std::sqrt(v2);
          vx *= scale;
          vy *= scale;
          vz *= scale;
        }
    }
  };

  struct NoSpeedCap
  {
    void
    apply(double &, double &, double &) const
    {}
  };

  // The skin criterion: the positions of the last list build and how far
  // each particle may move from there (Particles::half_skin).
  struct BuiltPositions
  {
    const double *x, *y, *z, *half_skin;
  };

  struct VerletStep
  {
    double dt          = 0;
    double gravity     = 0;
    double speed_limit = 0; // > 0: the settling cap
  };

  // The previous step's second half kick of [begin, end) (if `pending`), then
  // this step's first half kick and drift, in one pass over the particles.
  // Returns true if a particle moved beyond its half skin from `built` (or is
  // NaN): the list must be rebuilt.
  bool
  kick_drift(Particles            &p,
             std::size_t           begin,
             std::size_t           end,
             const VerletStep     &step,
             const BuiltPositions &built,
             bool                  pending);

  // The second half kick alone (the last step of a run).
  void
  kick(Particles        &p,
       std::size_t       begin,
       std::size_t       end,
       const VerletStep &step);

} // namespace shearband::dem
