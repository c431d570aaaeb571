#include "dem/geometry.h"

#include <algorithm>
#include <limits>

#include "common/contact_law.h"

namespace shearband::dem
{

  Geometry
  Geometry::from_scene(const Scene &scene)
  {
    const auto &g = scene.geometry;
    Geometry    geo;
    geo.type            = g.type;
    geo.bottom          = g.bottom;
    geo.r_in            = g.inner_radius;
    geo.r_split         = g.split_radius;
    geo.r_out           = g.outer_radius;
    geo.fill_height     = g.fill_height;
    geo.sector          = g.sector_angle * pi / 180.0;
    geo.periodic_sector = geo.ring() && g.sector_angle < 360.0;
    if (!geo.periodic_sector)
      geo.sector = 2 * pi;
    geo.end_cos = std::cos(geo.sector);
    geo.end_sin = std::sin(geo.sector);
    geo.lx      = g.box_lx;
    geo.ly      = g.box_ly;
    geo.omega   = 2 * pi * scene.drive.rotation_rate;
    // Generous: the loose packing before settling can be a few times H tall.
    geo.z_ceiling =
      50.0 * std::max(g.fill_height, 20 * scene.particles.radius_max);
    return geo;
  }

  namespace
  {
    // Distance from the half-plane through the z axis in direction (ux, uy).
    double
    half_plane_distance(double x, double y, double ux, double uy)
    {
      return x * ux + y * uy >= 0 ? std::abs(x * uy - y * ux) :
                                    std::hypot(x, y);
    }
  } // namespace

  double
  Geometry::distance_to_start_plane(double x, double y) const
  {
    return periodic_sector ? half_plane_distance(x, y, 1.0, 0.0) :
                             std::numeric_limits<double>::infinity();
  }

  double
  Geometry::distance_to_end_plane(double x, double y) const
  {
    return periodic_sector ? half_plane_distance(x, y, end_cos, end_sin) :
                             std::numeric_limits<double>::infinity();
  }

  double
  Geometry::distance_to_periodic_planes(double x, double y) const
  {
    return std::min(distance_to_start_plane(x, y), distance_to_end_plane(x, y));
  }

  bool
  Geometry::outside(double x, double y, double z, double a) const
  {
    if (!(std::isfinite(x) && std::isfinite(y) && std::isfinite(z)))
      return true;
    if (z < -a || z > z_ceiling)
      return true;
    if (!ring())
      return false; // x and y are periodic
    const double r = std::hypot(x, y);
    return r < r_in - a || r > r_out + a;
  }

  RadiusDistribution::RadiusDistribution(double a_min,
                                         double a_max,
                                         double a_mean)
    : lo_(a_min)
    , hi_(a_max)
    , mean_(a_mean)
    , slope_(0)
  {
    const double length = hi_ - lo_;
    if (length > 0)
      {
        // mean = mid + slope L^2 / 12; positivity of the pdf limits |slope| <=
        // 2 / L.
        slope_ = 12.0 * (a_mean - 0.5 * (lo_ + hi_)) / (length * length);
        slope_ = std::clamp(slope_, -2.0 / length, 2.0 / length);
        mean_  = 0.5 * (lo_ + hi_) + slope_ * length * length / 12.0;
      }
  }

  double
  RadiusDistribution::operator()(std::mt19937_64 &rng) const
  {
    const double length = hi_ - lo_;
    if (length <= 0)
      return lo_;
    const double q = std::uniform_real_distribution<double>(0.0, 1.0)(rng);
    // Inverse CDF of the linear pdf, u = a - mid: (slope/2) u^2 + u + K = 0.
    const double k = 0.5 * length - slope_ * length * length / 8.0 - q * length;
    const double u =
      -2.0 * k / (1.0 + std::sqrt(std::max(0.0, 1.0 - 2.0 * slope_ * k)));
    return std::clamp(0.5 * (lo_ + hi_) + u, lo_, hi_);
  }

  double
  RadiusDistribution::mean_cube() const
  {
    const double length = hi_ - lo_;
    if (length <= 0)
      return lo_ * lo_ * lo_;
    const int n   = 400;
    double    sum = 0;
    for (int i = 0; i < n; ++i)
      {
        const double a = lo_ + (i + 0.5) * length / n;
        sum += a * a * a * (1.0 + slope_ * (a - 0.5 * (lo_ + hi_))) / n;
      }
    return sum;
  }

} // namespace shearband::dem
