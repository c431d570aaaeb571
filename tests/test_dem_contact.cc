// The contact law against its closed forms, and energy conservation.
#include <catch2/catch.hpp>

#include <array>
#include <random>

#include "dem_fixtures.h"

using namespace shearband;

TEST_CASE("two spheres head-on: restitution and contact duration",
          "[dem][contact]")
{
  for (const double friction : {0.0, 0.5})
    {
      Scene scene                    = test::free_space_scene();
      scene.contact.normal_stiffness = 100;
      scene.contact.normal_damping   = 2e-3;
      scene.contact.friction         = friction;
      const double a = 1.1e-3, rho = 2000, m = sphere_mass(a, rho);
      const double tc     = contact_duration(100, 2e-3, 0.5 * m);
      const double e      = restitution(100, 2e-3, 0.5 * m);
      scene.dem.time_step = tc / 2000; // resolves t_c to 0.05 %
      dem::System  sys(scene, dem::Geometry::from_scene(scene));
      const double v = 0.01;
      test::add_mobile(sys, 0.5 - a - 1e-6, 0.5, 0.5, a, rho, v, 0, 0);
      test::add_mobile(sys, 0.5 + a + 1e-6, 0.5, 0.5, a, rho, -v, 0, 0);
      test::finish(sys);
      auto  &p       = sys.particles;
      double t_begin = -1, t_end = -1;
      for (int s = 0; s < 200000 && t_end < 0; ++s)
        {
          {
            const auto fault = sys.advance(1);
            INFO(fault.message);
            REQUIRE_FALSE(fault);
          }
          const bool touching = p.x[1] - p.x[0] < 2 * a;
          if (touching && t_begin < 0)
            t_begin = sys.time();
          if (!touching && t_begin >= 0)
            t_end = sys.time();
        }
      REQUIRE(t_end > 0);
      INFO("friction " << friction);
      CHECK((t_end - t_begin) == Approx(tc).epsilon(0.01));
      CHECK((p.vx[1] - p.vx[0]) / (2 * v) == Approx(e).epsilon(0.01));
      CHECK(p.vx[0] + p.vx[1] == Approx(0).margin(1e-12)); // momentum
      CHECK(p.vy[0] == 0.0);
    }
}

TEST_CASE("undamped elastic gas under gravity conserves energy",
          "[dem][energy]")
{
  Scene scene           = test::free_space_scene();
  scene.geometry.box_lx = scene.geometry.box_ly = 0.02;
  scene.dem.gravity                             = 9.81;
  scene.contact.normal_damping                  = 0;
  scene.contact.normal_stiffness =
    1e4; // stiff enough for ~1 % overlaps at the impact speeds
  const double    a = 1e-3, rho = 2000;
  dem::System     sys(scene, dem::Geometry::from_scene(scene));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 8; ++k)
        test::add_mobile(sys,
                         (i + 0.5) * 0.004,
                         (j + 0.5) * 0.004,
                         0.002 + k * 0.003,
                         a,
                         rho,
                         u(rng),
                         u(rng),
                         u(rng));
  test::finish(sys);
  auto energy = [&] {
    return sys.kinetic_energy() + sys.gravitational_energy() +
           sys.elastic_energy();
  };
  const double e0    = energy();
  double       worst = 0;
  for (int block = 0; block < 100; ++block)
    {
      {
        const auto fault = sys.advance(1000);
        INFO(fault.message);
        REQUIRE_FALSE(fault);
      }
      worst = std::max(worst, std::abs(energy() - e0) / e0);
    }
  INFO("dt = " << sys.dt << " s, worst relative energy error over 1e5 steps "
               << worst);
  CHECK(worst < 1e-4);
}

TEST_CASE("ring walls: each touching wall once, with the exact overlap, "
          "down to one ulp from contact",
          "[dem][contact]")
{
  const dem::Walls                       walls{true, 0.02, 0.11};
  const double                           a = 0.0011;
  std::mt19937_64                        rng(7);
  std::uniform_real_distribution<double> angle(0, 1.5);
  // The overlaps of the plain formulas (no pre-test on r^2).
  auto expected = [&](double x, double y, double z) {
    const double rr = std::sqrt(x * x + y * y);
    return std::array<double, 3>{a - z,
                                 a - (rr - walls.r_in),
                                 a - (walls.r_out - rr)};
  };
  int touching = 0, calls = 0;
  for (const double edge : {walls.r_in + a, walls.r_out - a, 0.05})
    for (int ulps = -3; ulps <= 3; ++ulps)
      for (int k = 0; k < 20; ++k)
        {
          double r = edge;
          for (int u = 0; u < std::abs(ulps); ++u)
            r = std::nextafter(r, ulps < 0 ? 0.0 : 1.0);
          const double          phi = angle(rng);
          const double          x = r * std::cos(phi), y = r * std::sin(phi);
          const double          z    = (k % 2 == 0) ? 0.5 * a : 0.05;
          const auto            want = expected(x, y, z);
          std::array<double, 3> got{0, 0, 0};
          dem::for_each_wall(walls,
                             x,
                             y,
                             z,
                             a,
                             [&](double       delta,
                                 double       nx,
                                 double       ny,
                                 double       nz,
                                 std::int64_t wall) {
                               ++calls;
                               CHECK(delta > 0);
                               CHECK(std::abs(nx * nx + ny * ny + nz * nz - 1) <
                                     1e-15);
                               got[std::size_t(-1 - wall)] = delta;
                             });
          for (std::size_t w = 0; w < 3; ++w)
            {
              INFO("r = " << r << ", z = " << z << ", wall " << w);
              CHECK(got[w] == (want[w] > 0 ? want[w] : 0.0));
              touching += want[w] > 0;
            }
        }
  CHECK(calls == touching);
  CHECK(touching > 100); // the sweep does reach both cylinders and the floor
}
