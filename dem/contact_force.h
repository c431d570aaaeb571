// The contact law of DESIGN.md §2 for one contact, on values: a linear
// spring-dashpot normal force that never pulls, and a tangential spring with
// viscous damping under a Coulomb cap. The pair loop, the walls, the contact
// output and the energy all call these.
#pragma once

#include <cmath>
#include <cstdint>

namespace shearband::dem
{

  struct ContactParameters
  {
    double kn = 0, gamma_n = 0; // N/m, kg/s
    double friction = 0;        // Coulomb coefficient; 0 = frictionless kernel
    double kt = 0, gamma_t = 0; // N/m, kg/s
  };

  // Two spheres at separation r = x_i - x_j whose radii add to `sum`: the
  // distance d, the unit normal n = r / d (from j to i) and the overlap
  // delta = sum - d. False when they do not touch.
  struct PairGeometry
  {
    double d, nx, ny, nz, delta;
  };
  inline bool
  touching(double rx, double ry, double rz, double sum, PairGeometry &g)
  {
    const double d2 = rx * rx + ry * ry + rz * rz;
    if (d2 >= sum * sum)
      return false;
    g.d                = std::sqrt(d2);
    const double inv_d = 1.0 / g.d;
    g.nx               = rx * inv_d;
    g.ny               = ry * inv_d;
    g.nz               = rz * inv_d;
    g.delta            = sum - g.d;
    return true;
  }

  // f_n = max(0, k_n delta - gamma_n v_n), v_n the normal approach speed
  // taken positive when the contact opens.
  inline double
  normal_force(double kn, double gamma_n, double delta, double vn)
  {
    const double fn = kn * delta - gamma_n * vn;
    return fn > 0 ? fn : 0;
  }

  // The tangential force of a contact with normal n, tangential slip velocity
  // vt and spring e (in the frame of the row's particle): the spring is turned
  // into the tangent plane at its length and stretched by vt dt; the force
  // -k_t e - gamma_t vt is capped at mu f_n, and a capped spring is shortened
  // to match (Cundall-Strack).
  struct Tangential
  {
    double fx, fy, fz;
  };
  inline Tangential
  tangential_force(double  kt,
                   double  gamma_t,
                   double  mu,
                   double  fn,
                   double  dt,
                   double  nx,
                   double  ny,
                   double  nz,
                   double  vtx,
                   double  vty,
                   double  vtz,
                   double &ex,
                   double &ey,
                   double &ez)
  {
    const double len0 = std::sqrt(ex * ex + ey * ey + ez * ez);
    const double en   = ex * nx + ey * ny + ez * nz;
    ex -= en * nx;
    ey -= en * ny;
    ez -= en * nz;
    const double len1 = std::sqrt(ex * ex + ey * ey + ez * ez);
    if (len1 > 0)
      {
        const double sc = len0 / len1;
        ex *= sc;
        ey *= sc;
        ez *= sc;
      }
    ex += vtx * dt;
    ey += vty * dt;
    ez += vtz * dt;
    double ftx = -kt * ex - gamma_t * vtx, fty = -kt * ey - gamma_t * vty,
           ftz       = -kt * ez - gamma_t * vtz;
    const double ft  = std::sqrt(ftx * ftx + fty * fty + ftz * ftz);
    const double cap = mu * fn;
    if (ft > cap)
      {
        const double sc = ft > 0 ? cap / ft : 0;
        ftx *= sc;
        fty *= sc;
        ftz *= sc;
        ex = -(ftx + gamma_t * vtx) / kt;
        ey = -(fty + gamma_t * vty) / kt;
        ez = -(ftz + gamma_t * vtz) / kt;
      }
    return {ftx, fty, ftz};
  }

  // The elastic part of a tangential spring's force, -k_t e, under the
  // Coulomb cap mu f_n (the contact output: the spring as the step left it).
  inline Tangential
  elastic_tangential_force(double kt,
                           double mu,
                           double fn,
                           double ex,
                           double ey,
                           double ez)
  {
    double       ftx = -kt * ex, fty = -kt * ey, ftz = -kt * ez;
    const double ft  = std::sqrt(ftx * ftx + fty * fty + ftz * ftz);
    const double cap = mu * fn;
    if (ft > cap)
      {
        ftx *= cap / ft;
        fty *= cap / ft;
        ftz *= cap / ft;
      }
    return {ftx, fty, ftz};
  }

  // The smooth frictionless walls: the bottom plane z = 0 and, in a ring
  // cell, the cylinders r = r_in and r = r_out.
  struct Walls
  {
    bool   ring  = false;
    double r_in  = 0;
    double r_out = 0;
  };
  enum WallId : std::int64_t
  {
    bottom_wall         = -1,
    inner_cylinder_wall = -2,
    outer_cylinder_wall = -3
  };

  // Calls f(delta, nx, ny, nz, wall) for each wall that a sphere of radius a
  // at (x, y, z) touches, with its overlap delta > 0 and the wall's unit
  // normal into the cell.
  template <class F>
  inline void
  for_each_wall(const Walls &w, double x, double y, double z, double a, F &&f)
  {
    const double bottom = a - z;
    if (bottom > 0)
      f(bottom, 0.0, 0.0, 1.0, bottom_wall);
    if (!w.ring)
      return;
    // Most spheres are far from both cylinders: r^2 decides that without the
    // square root and the divisions, with a margin far above their rounding,
    // so that the spheres near a wall get the exact test below.
    const double rr2 = x * x + y * y, inner = w.r_in + a, outer = w.r_out - a;
    if (rr2 > inner * inner * (1 + 1e-12) && rr2 < outer * outer * (1 - 1e-12))
      return;
    const double rr = std::sqrt(rr2);
    const double ex = x / rr, ey = y / rr;
    const double d_in = a - (rr - w.r_in), d_out = a - (w.r_out - rr);
    if (d_in > 0)
      f(d_in, ex, ey, 0.0, inner_cylinder_wall);
    if (d_out > 0)
      f(d_out, -ex, -ey, 0.0, outer_cylinder_wall);
  }

} // namespace shearband::dem
