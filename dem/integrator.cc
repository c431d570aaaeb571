#include "dem/integrator.h"

namespace shearband::dem
{

  namespace
  {

    // Pending: the previous step's second half kick (then the cap). Drift: this
    // step's first half kick and the drift, with the skin check. Both half
    // kicks add the same acceleration, computed once.
    template <bool Pending, bool Drift, class Cap>
    int
    translate(std::size_t b,
              std::size_t e,
              double      dt,
              double      g,
              const Cap  &cap,
              const double *__restrict fx,
              const double *__restrict fy,
              const double *__restrict fz,
              const double *__restrict inv_mass,
              double *__restrict vx,
              double *__restrict vy,
              double *__restrict vz,
              double *__restrict x,
              double *__restrict y,
              double *__restrict z,
              const double *__restrict xb,
              const double *__restrict yb,
              const double *__restrict zb,
              const double *__restrict half_skin)
    {
      const double half = 0.5 * dt;
      int          far  = 0;
      for (std::size_t i = b; i < e; ++i)
        {
          const double im = inv_mass[i];
          const double ax = half * fx[i] * im, ay = half * fy[i] * im,
                       az = half * (fz[i] * im - g);
          double vxi = vx[i], vyi = vy[i], vzi = vz[i];
          if constexpr (Pending)
            {
              vxi += ax;
              vyi += ay;
              vzi += az;
              cap.apply(vxi, vyi, vzi);
            }
          if constexpr (Drift)
            {
              vxi += ax;
              vyi += ay;
              vzi += az;
            }
          vx[i] = vxi;
          vy[i] = vyi;
          vz[i] = vzi;
          if constexpr (Drift)
            {
              const double xi = x[i] + dt * vxi, yi = y[i] + dt * vyi,
                           zi = z[i] + dt * vzi;
              x[i]            = xi;
              y[i]            = yi;
              z[i]            = zi;
              const double dx = xi - xb[i], dy = yi - yb[i], dz = zi - zb[i];
              const double h = half_skin[i];
              far |= !(dx * dx + dy * dy + dz * dz <= h * h); // also for NaN
            }
        }
      return far;
    }

    template <bool Pending, bool Drift>
    void
    spin(std::size_t b,
         std::size_t e,
         double      dt,
         const double *__restrict tx,
         const double *__restrict ty,
         const double *__restrict tz,
         const double *__restrict inv_inertia,
         double *__restrict wx,
         double *__restrict wy,
         double *__restrict wz)
    {
      const double half = 0.5 * dt;
      for (std::size_t i = b; i < e; ++i)
        {
          const double ii = inv_inertia[i];
          const double ax = half * tx[i] * ii, ay = half * ty[i] * ii,
                       az = half * tz[i] * ii;
          if constexpr (Pending)
            {
              wx[i] += ax;
              wy[i] += ay;
              wz[i] += az;
            }
          if constexpr (Drift)
            {
              wx[i] += ax;
              wy[i] += ay;
              wz[i] += az;
            }
        }
    }

    template <bool Pending, bool Drift, class Cap>
    bool
    verlet(Particles            &p,
           std::size_t           b,
           std::size_t           e,
           const VerletStep     &step,
           const BuiltPositions &built,
           const Cap            &cap)
    {
      const int far = translate<Pending, Drift>(b,
                                                e,
                                                step.dt,
                                                step.gravity,
                                                cap,
                                                p.fx.data(),
                                                p.fy.data(),
                                                p.fz.data(),
                                                p.inv_mass.data(),
                                                p.vx.data(),
                                                p.vy.data(),
                                                p.vz.data(),
                                                p.x.data(),
                                                p.y.data(),
                                                p.z.data(),
                                                built.x,
                                                built.y,
                                                built.z,
                                                built.half_skin);
      if (p.rotations)
        spin<Pending, Drift>(b,
                             e,
                             step.dt,
                             p.tx.data(),
                             p.ty.data(),
                             p.tz.data(),
                             p.inv_inertia.data(),
                             p.wx.data(),
                             p.wy.data(),
                             p.wz.data());
      return far != 0;
    }

    template <bool Pending, bool Drift>
    bool
    verlet(Particles            &p,
           std::size_t           b,
           std::size_t           e,
           const VerletStep     &step,
           const BuiltPositions &built)
    {
      if (step.speed_limit > 0)
        return verlet<Pending, Drift>(
          p, b, e, step, built, SpeedCap{step.speed_limit});
      return verlet<Pending, Drift>(p, b, e, step, built, NoSpeedCap{});
    }

  } // namespace

  bool
  kick_drift(Particles            &p,
             std::size_t           begin,
             std::size_t           end,
             const VerletStep     &step,
             const BuiltPositions &built,
             bool                  pending)
  {
    return pending ? verlet<true, true>(p, begin, end, step, built) :
                     verlet<false, true>(p, begin, end, step, built);
  }

  void
  kick(Particles &p, std::size_t begin, std::size_t end, const VerletStep &step)
  {
    verlet<true, false>(p, begin, end, step, BuiltPositions{});
  }

} // namespace shearband::dem
