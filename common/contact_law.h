// Closed forms of the linear spring-dashpot contact (DESIGN.md §2), shared by
// the DEM engine, the scene validation and the tests.
#pragma once

#include <cmath>

#include "common/scene.h"

namespace shearband
{

  constexpr double pi = 3.14159265358979323846;

  inline double
  sphere_mass(double radius, double density)
  {
    return density * 4.0 / 3.0 * pi * radius * radius * radius;
  }

  // t_c = pi / sqrt(k/m_r - (gamma/(2 m_r))^2); +inf for an overdamped contact.
  inline double
  contact_duration(double k, double gamma, double reduced_mass)
  {
    const double w0sq = k / reduced_mass;
    const double eta  = gamma / (2.0 * reduced_mass);
    const double wsq  = w0sq - eta * eta;
    return wsq > 0 ? pi / std::sqrt(wsq) : INFINITY;
  }

  // e = exp(-gamma t_c / (2 m_r))
  inline double
  restitution(double k, double gamma, double reduced_mass)
  {
    return std::exp(-gamma * contact_duration(k, gamma, reduced_mass) /
                    (2.0 * reduced_mass));
  }

  // The shortest contact duration of a scene: two spheres of the smallest
  // radius (the pair that damping overdamps first).
  inline double
  shortest_contact_duration(double k,
                            double gamma,
                            double radius_min,
                            double density)
  {
    const double m = sphere_mass(radius_min, density);
    return contact_duration(k, gamma, 0.5 * m);
  }

  // The scene's t_c, which sets the time step (t_c/50 by default, > t_c/10
  // refused): two spheres of the mean radius, as in the seed (t_c = 7.4e-4 s
  // for k = 100 N/m, a = 1.1 mm). With the seed's radii 0.78-1.56 mm, t_c/50 is
  // still 1/30 of the smallest pair's contact.
  inline double
  scene_contact_duration(double k,
                         double gamma,
                         double mean_radius,
                         double density)
  {
    const double m = sphere_mass(mean_radius, density);
    return contact_duration(k, gamma, 0.5 * m);
  }

  // dem/time step and dem/skin with their defaults (0 = t_c/50; 0 = 0.1 mean
  // diameter): one definition for the engine, the scene checks and the LAMMPS
  // export.
  inline double
  scene_time_step(const Scene &s)
  {
    const auto &p = s.particles;
    return s.dem.time_step > 0 ?
             s.dem.time_step :
             scene_contact_duration(s.contact.normal_stiffness,
                                    s.contact.normal_damping,
                                    p.mean_radius,
                                    p.density) /
               50.0;
  }
  inline double
  scene_skin(const Scene &s)
  {
    return s.dem.skin > 0 ? s.dem.skin : 0.2 * s.particles.mean_radius;
  }

} // namespace shearband
