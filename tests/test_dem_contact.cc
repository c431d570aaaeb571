// The contact law against its closed forms, and energy conservation.
#include <catch2/catch.hpp>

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
