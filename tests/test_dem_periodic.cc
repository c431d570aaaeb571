// Rotational periodicity: a sector run equals the full-ring run up to the
// rotation of what crossed the plane.
#include <catch2/catch.hpp>

#include "dem/periodic_images.h"
#include "dem_fixtures.h"

using namespace shearband;

namespace
{

  Scene
  ring_scene(double sector_degrees)
  {
    Scene s                 = test::free_space_scene();
    s.geometry.type         = GeometryType::split_bottom;
    s.geometry.sector_angle = sector_degrees;
    s.contact.normal_stiffness =
      0.1; // soft: the contact lasts 14 ms, long enough to cross the plane
    s.contact.normal_damping = 0;
    s.contact.friction       = 0.5;
    s.dem.skin =
      2e-5; // frequent rebuilds, so the crossing particle is wrapped soon
    return s;
  }

  // A touches the plane phi = Phi from inside, B sits next to it further in;
  // both drift across the plane, A presses on B and slides upward along it.
  void
  place_pair(dem::System &sys, double phi)
  {
    const double a = 1e-3, rho = 2000, r = 0.06;
    const double ux = std::cos(phi), uy = std::sin(phi);
    const double nx = std::sin(phi), ny = -std::cos(phi); // into the sector
    const double ax = r * ux + 0.3e-3 * nx, ay = r * uy + 0.3e-3 * ny;
    const double drift = 0.05, press = 1e-3;
    test::add_mobile(sys,
                     ax,
                     ay,
                     0.05,
                     a,
                     rho,
                     (-drift + press) * nx,
                     (-drift + press) * ny,
                     0.002);
    test::add_mobile(sys,
                     ax + 2 * a * nx,
                     ay + 2 * a * ny,
                     0.05,
                     a,
                     rho,
                     -drift * nx,
                     -drift * ny,
                     0);
    test::finish(sys);
  }

} // namespace

TEST_CASE(
  "a particle crossing the periodic plane re-enters rotated, with its spring",
  "[dem][periodic]")
{
  const double phi_deg = 30, phi = phi_deg * pi / 180;
  Scene        sector = ring_scene(phi_deg), full = ring_scene(360);
  dem::System  per(sector, dem::Geometry::from_scene(sector));
  dem::System  ref(full, dem::Geometry::from_scene(full));
  per.dt = ref.dt =
    contact_duration(0.1, 0, 0.5 * sphere_mass(1e-3, 2000)) / 500;
  place_pair(per, phi);
  place_pair(ref, phi);
  REQUIRE(per.particles.n_total > 2); // ghosts exist across the plane
  const long long steps = (long long)(0.009 / per.dt);
  REQUIRE_FALSE(per.advance(steps));
  REQUIRE_FALSE(ref.advance(steps));

  auto index_of = [](const dem::System &s, std::int64_t id) {
    for (std::size_t i = 0; i < s.particles.n_mobile; ++i)
      if (s.particles.id[i] == id)
        return i;
    FAIL("particle " << id << " lost");
    return std::size_t(0);
  };
  const auto       &P  = per.particles;
  const auto       &R  = ref.particles;
  const std::size_t ia = index_of(per, 0), ja = index_of(ref, 0),
                    ib = index_of(per, 1), jb = index_of(ref, 1);
  // A has wrapped to phi ~ 0 in the sector; B is still near phi = Phi.
  REQUIRE(std::atan2(P.y[ia], P.x[ia]) < 0.01);
  REQUIRE(std::atan2(R.y[ja], R.x[ja]) > phi);
  const dem::ImageTransform back{std::cos(phi),
                                 -std::sin(phi),
                                 0,
                                 0}; // rotation by -Phi
  auto                      rotated = [&](double x, double y) {
    back.apply_vector(x, y);
    return std::pair<double, double>{x, y};
  };
  const double tol = 1e-9;
  auto [x, y]      = rotated(R.x[ja], R.y[ja]);
  CHECK(P.x[ia] == Approx(x).margin(tol * 0.06));
  CHECK(P.y[ia] == Approx(y).margin(tol * 0.06));
  CHECK(P.z[ia] == Approx(R.z[ja]).margin(tol * 0.06));
  auto [vx, vy] = rotated(R.vx[ja], R.vy[ja]);
  CHECK(P.vx[ia] == Approx(vx).margin(tol * 0.05));
  CHECK(P.vy[ia] == Approx(vy).margin(tol * 0.05));
  auto [wx, wy] = rotated(R.wx[ja], R.wy[ja]);
  CHECK(P.wx[ia] == Approx(wx).margin(1e-6 * std::abs(R.wx[ja]) + 1e-12));
  CHECK(P.wy[ia] == Approx(wy).margin(1e-6 * std::abs(R.wy[ja]) + 1e-12));
  // The tangential spring of the A-B contact, owned by A, rotated with A.
  const int S = dem::Particles::spring_slots;
  INFO("ref partner " << R.spring_partner[ja * S] << " distance "
                      << std::hypot(R.x[ja] - R.x[jb],
                                    R.y[ja] - R.y[jb],
                                    R.z[ja] - R.z[jb]));
  REQUIRE(P.spring_partner[ia * S] == 1);
  REQUIRE(R.spring_partner[ja * S] == 1);
  const double spring =
    std::hypot(R.spring_x[ja * S], R.spring_y[ja * S], R.spring_z[ja * S]);
  REQUIRE(spring > 0);
  auto [sx, sy] = rotated(R.spring_x[ja * S], R.spring_y[ja * S]);
  CHECK(P.spring_x[ia * S] == Approx(sx).margin(1e-6 * spring));
  CHECK(P.spring_y[ia * S] == Approx(sy).margin(1e-6 * spring));
  CHECK(P.spring_z[ia * S] == Approx(R.spring_z[ja * S]).margin(1e-6 * spring));
  // The contact across the plane: equal and opposite forces in the rotated
  // frame.
  const double f = std::hypot(R.fx[ja], R.fy[ja], R.fz[ja]);
  REQUIRE(f > 0);
  double                    fax = P.fx[ia], fay = P.fy[ia];
  const dem::ImageTransform forth{std::cos(phi), std::sin(phi), 0, 0};
  forth.apply_vector(fax, fay); // A's force in B's frame
  CHECK(fax == Approx(-P.fx[ib]).margin(1e-9 * f));
  CHECK(fay == Approx(-P.fy[ib]).margin(1e-9 * f));
  CHECK(P.fz[ia] == Approx(-P.fz[ib]).margin(1e-9 * f));
  CHECK(P.fx[ib] == Approx(R.fx[jb]).margin(1e-6 * f));
  CHECK(P.fy[ib] == Approx(R.fy[jb]).margin(1e-6 * f));
}

// wrap_mobile skips atan2 for the particles clearly inside a sector of at most
// pi; those within rounding of a plane, and every particle of a wider sector,
// go through it. Points a few ulps either side of both planes must land where
// the atan2 decision alone puts them, bit for bit.
TEST_CASE(
  "wrap_mobile: the in-sector test decides as atan2 does, down to one ulp from either plane",
  "[dem][periodic]")
{
  for (const double degrees : {30.0, 90.0, 180.0, 270.0})
    {
      dem::Geometry geometry;
      geometry.type            = GeometryType::split_bottom;
      geometry.sector          = degrees * pi / 180;
      geometry.periodic_sector = true;
      geometry.end_cos         = std::cos(geometry.sector);
      geometry.end_sin         = std::sin(geometry.sector);
      const auto images        = dem::periodic_images(geometry);

      std::vector<double> xs, ys;
      for (const double r : {0.0147, 0.06, 0.11})
        for (const double plane : {0.0, geometry.sector})
          {
            // Exactly on the plane's direction, then nudged by ulps in y
            // and in x, and by small angles.
            const double px = r * std::cos(plane), py = r * std::sin(plane);
            for (int k = -3; k <= 3; ++k)
              {
                double y = py, x = px;
                for (int u = 0; u < std::abs(k); ++u)
                  {
                    y = std::nextafter(y, k > 0 ? 1.0 : -1.0);
                    x = std::nextafter(x, k > 0 ? 1.0 : -1.0);
                  }
                xs.push_back(px);
                ys.push_back(y);
                xs.push_back(x);
                ys.push_back(py);
              }
            for (const double da : {-1e-6, -1e-11, -1e-13, 1e-13, 1e-11, 1e-6})
              {
                xs.push_back(r * std::cos(plane + da));
                ys.push_back(r * std::sin(plane + da));
              }
          }
      xs.push_back(0.05); // well inside, and on the far side of the axis
      ys.push_back(0.05 * std::tan(geometry.sector / 2));
      xs.push_back(-0.05);
      ys.push_back(-1e-300);

      const std::size_t n = xs.size();
      dem::Particles    p;
      p.n_mobile = p.n_real = p.n_total = n;
      for (auto *v :
           {&p.x, &p.y, &p.z, &p.vx, &p.vy, &p.vz, &p.fx, &p.fy, &p.fz})
        v->assign(n, 0.0);
      p.x = xs;
      p.y = ys;
      for (std::size_t i = 0; i < n; ++i)
        {
          p.vx[i] = 1.0 + i;
          p.fy[i] = -2.0 - i;
        }
      dem::Particles expected = p;
      std::size_t    wrapped  = 0;
      for (std::size_t i = 0; i < n; ++i)
        {
          double phi = std::atan2(expected.y[i], expected.x[i]);
          if (phi < 0)
            phi += 2 * pi;
          if (phi < geometry.sector)
            continue;
          ++wrapped;
          dem::transform_particle(expected,
                                  i,
                                  (phi - geometry.sector) < (2 * pi - phi) ?
                                    images[1] :
                                    images[0]);
        }
      dem::wrap_mobile(p, geometry, images);
      INFO("sector " << degrees << " degrees, " << n << " points, " << wrapped
                     << " wrapped by atan2");
      CHECK(wrapped > 10);
      CHECK(wrapped < n - 10);
      for (std::size_t i = 0; i < n; ++i)
        {
          INFO("point " << i << " at (" << xs[i] << ", " << ys[i] << ")");
          CHECK(p.x[i] == expected.x[i]);
          CHECK(p.y[i] == expected.y[i]);
          CHECK(p.vx[i] == expected.vx[i]);
          CHECK(p.fy[i] == expected.fy[i]);
        }
    }
}
