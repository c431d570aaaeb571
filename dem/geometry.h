// The container of a DEM scene: smooth walls, periodicity and the moving parts.
//  - split_bottom / couette: inner cylinder R_i (at rest), outer cylinder R_o
//  and,
//    for split_bottom, the bottom ring r > R_s rotating with Omega about z; a
//    periodic sector [0, Phi) with rotational periodicity when Phi < 360
//    degrees.
//  - box: periodic in x and y, flat wall at z = 0.
// Smooth walls are frictionless planes/cylinders that only keep particles in;
// the drive and the roughness come from glued particles
// (dem/wall_particles.cc).
#pragma once

#include <cmath>
#include <random>

#include "common/scene.h"

namespace shearband::dem
{

  struct Geometry
  {
    GeometryType type   = GeometryType::box;
    BottomType   bottom = BottomType::split;
    double       r_in = 0, r_split = 0, r_out = 0, fill_height = 0;
    double       sector = 2 * 3.14159265358979323846; // opening angle Phi [rad]
    bool         periodic_sector = false;             // Phi < 2 pi
    double       end_cos = 1, end_sin = 0; // direction of the plane phi = Phi
    double       lx = 0, ly = 0;           // box
    double       omega     = 0;            // drive [rad/s] once shearing starts
    double       z_ceiling = 0;            // a particle above this has escaped

    static Geometry
    from_scene(const Scene &scene);

    bool
    ring() const
    {
      return type != GeometryType::box;
    }
    // Angular velocity of the bottom at radius r during shear (split at R_s).
    double
    bottom_omega(double r) const
    {
      return (type == GeometryType::split_bottom &&
              bottom == BottomType::split && r > r_split) ?
               omega :
               0.0;
    }
    // True if a sphere centre is where no particle can legitimately be.
    bool
    outside(double x, double y, double z, double a) const;
    // Distance of (x, y) from the periodic half-plane phi = 0 (start) or phi =
    // Phi (end), and from the nearer of the two (+inf when the sector is the
    // full ring).
    double
    distance_to_start_plane(double x, double y) const;
    double
    distance_to_end_plane(double x, double y) const;
    double
    distance_to_periodic_planes(double x, double y) const;
  };

  // A periodic image: x' = R(angle) x + (shift_x, shift_y, 0), R a rotation
  // about z.
  struct ImageTransform
  {
    double c = 1, s = 0, shift_x = 0, shift_y = 0;
    void
    apply_point(double &x, double &y) const
    {
      const double xn = c * x - s * y + shift_x;
      y               = s * x + c * y + shift_y;
      x               = xn;
    }
    void
    apply_vector(double &x, double &y) const
    {
      const double xn = c * x - s * y;
      y               = s * x + c * y;
      x               = xn;
    }
    void
    apply_inverse_vector(double &x, double &y) const
    {
      const double xn = c * x + s * y;
      y               = -s * x + c * y;
      x               = xn;
    }
  };

  // Radii with a linear probability density on [radius min, radius max] whose
  // mean is the scene's mean radius (uniform when the mean is the midpoint).
  class RadiusDistribution
  {
  public:
    RadiusDistribution(double a_min, double a_max, double a_mean);
    double
    operator()(std::mt19937_64 &rng) const;
    double
    mean_cube() const; // <a^3>, for volume estimates

  private:
    double lo_, hi_, mean_, slope_; // pdf = (1 + slope (a - mid)) / (hi - lo)
  };

} // namespace shearband::dem
