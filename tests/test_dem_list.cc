// The neighbour list against a brute-force search: right after a build, every
// pair within the sum of the radii plus the two half skins is listed exactly
// once, and nothing else is, in a periodic sector with glued walls and ghost
// images; and between builds no touching pair is missing.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <tuple>
#include <vector>

#include "dem/checkpoint.h"
#include "dem/preparation.h"
#include "dem_fixtures.h"

using namespace shearband;

namespace
{

  // A pair by what it is physically: the two real particles (ghosts by their
  // source) and whether it reaches across the periodic plane.
  using Pair = std::tuple<std::int64_t, std::int64_t, bool>;

  std::size_t
  source_of(const dem::System &sys, std::size_t j)
  {
    const auto &p = sys.particles;
    return j < p.n_real ? j : sys.list.ghost_source[j - p.n_real];
  }

  Pair
  pair_of(const dem::System &sys, std::size_t i, std::size_t j)
  {
    const auto        &p = sys.particles;
    const std::int64_t a = p.id[i], b = p.id[source_of(sys, j)];
    return {std::min(a, b), std::max(a, b), j >= p.n_real};
  }


  std::vector<Pair>
  listed_pairs(const dem::System &sys)
  {
    std::vector<Pair> pairs;
    for (std::size_t i = 0; i < sys.particles.n_mobile; ++i)
      for (auto k = sys.list.row_start[i]; k < sys.list.row_start[i + 1]; ++k)
        pairs.push_back(pair_of(sys, i, sys.list.partner[k]));
    std::sort(pairs.begin(), pairs.end());
    return pairs;
  }

  // Every pair of a mobile particle with any other particle or image within
  // reach (the radii and the half skins of the last build), once.
  std::vector<Pair>
  pairs_within_reach(const dem::System &sys)
  {
    const auto       &p = sys.particles;
    std::vector<Pair> pairs;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      for (std::size_t j = 0; j < p.n_total; ++j)
        {
          if (source_of(sys, j) == i)
            continue;
          const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j],
                       dz = p.z[i] - p.z[j];
          const double reach =
            (p.radius[i] + p.half_skin[i]) + (p.radius[j] + p.half_skin[j]);
          if (dx * dx + dy * dy + dz * dz < reach * reach)
            pairs.push_back(pair_of(sys, i, j));
        }
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    return pairs;
  }

  // 400 spheres of radius ratio 2 (as the seed's) in a 30 degree sector of
  // the ring, under gravity, for the shear drive.
  Scene
  sector_scene()
  {
    Scene s                            = test::free_space_scene();
    s.geometry.type                    = GeometryType::split_bottom;
    s.geometry.sector_angle            = 30;
    s.geometry.fill_height             = 0.01;
    s.particles.number                 = 400;
    s.particles.radius_min             = 0.7e-3;
    s.particles.radius_max             = 1.4e-3;
    s.particles.mean_radius            = 1e-3;
    s.dem.gravity                      = 9.81;
    s.drive.rotation_rate              = 0.1;
    s.particles.settle_energy_fraction = 1e-2;
    return s;
  }

} // namespace

TEST_CASE("neighbour list: every pair within reach once, nothing else",
          "[dem][list]")
{
  for (const int threads : {1, 2})
    {
      const Scene     s = sector_scene();
      dem::System     sys(s, dem::Geometry::from_scene(s));
      std::mt19937_64 rng(11);
      dem::populate(sys, s, rng);
      sys.threads       = threads;
      sys.overlap_limit = 0.5; // the glued bumps hit hard; only geometry counts
      sys.initialise();
      // Poured loosely: settle into contact first.
      sys.speed_limit = dem::settling_speed_limit(s);
      test::run_for(sys, 0.1);
      sys.speed_limit = 0;
      sys.start_shearing();
      // Poured with a margin to the periodic planes: sheared across them.
      test::run_for(sys, 0.06);
      // Step until the list is rebuilt, so that it is checked at the
      // positions it was built from, after particles moved and were resorted.
      int         checked  = 0;
      std::size_t enlarged = 0; // particles with more than twice skin / 2
      for (int step = 0; step < 4000 && checked < 3; ++step)
        {
          const long long builds = sys.list.builds;
          const auto      fault  = sys.advance(1);
          INFO(fault.message);
          REQUIRE_FALSE(fault);
          if (sys.list.builds == builds)
            continue;
          const auto &p = sys.particles;
          for (std::size_t i = 0; i < p.n_mobile; ++i)
            REQUIRE(p.x[i] == sys.list.x_built[i]);
          INFO(threads << " threads, build " << sys.list.builds << ", "
                       << p.n_mobile << " mobile, " << p.n_total - p.n_real
                       << " ghosts, time " << sys.time());
          // Each row: the partners touching first, then the others, each part
          // by index (an order of the positions alone).
          for (std::size_t i = 0; i < p.n_mobile; ++i)
            {
              std::vector<std::pair<bool, std::uint32_t>> row;
              for (auto k = sys.list.row_start[i];
                   k < sys.list.row_start[i + 1];
                   ++k)
                {
                  const std::uint32_t j = sys.list.partner[k];
                  const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j],
                               dz      = p.z[i] - p.z[j];
                  const double contact = p.radius[i] + p.radius[j];
                  row.push_back(
                    {!(dx * dx + dy * dy + dz * dz < contact * contact), j});
                }
              REQUIRE(std::is_sorted(row.begin(), row.end()));
            }
          // Each half skin: skin / 2, or more for a particle that moved
          // far, within what the cells (2 radius_max + skin) cover.
          const double radius_max = sys.radius_max;
          for (std::size_t i = 0; i < p.n_total; ++i)
            {
              INFO("particle " << i);
              REQUIRE(p.half_skin[i] >= 0.5 * sys.skin);
              REQUIRE(p.radius[i] + p.half_skin[i] <=
                      radius_max + 0.5 * sys.skin * (1 + 1e-12));
            }
          enlarged += std::count_if(p.half_skin.begin(),
                                    p.half_skin.begin() + p.n_mobile,
                                    [&](double h) { return h > sys.skin; });
          const auto listed = listed_pairs(sys);
          const auto within = pairs_within_reach(sys);
          REQUIRE(std::adjacent_find(listed.begin(), listed.end()) ==
                  listed.end()); // no pair twice
          CHECK(listed == within);
          CHECK(within.size() > 2 * p.n_mobile);
          CHECK(std::count_if(within.begin(), within.end(), [](const Pair &q) {
                  return std::get<2>(q);
                }) > 10); // across the periodic plane
          ++checked;
        }
      CHECK(checked == 3);
      CHECK(enlarged > 0); // the fast particles' skins grew
    }
}

TEST_CASE("neighbour list: every touching pair is listed at every step, also "
          "when the skin grows between builds",
          "[dem][list]")
{
  // A run resumed with a larger dem/skin keeps the checkpoint's list, built
  // with the smaller one, until its criterion calls for a rebuild: that
  // criterion must be the list's skin, not the new one.
  for (const int threads : {1, 2})
    {
      Scene s    = sector_scene();
      s.dem.skin = 2e-5; // rebuilt every few steps
      dem::System     sys(s, dem::Geometry::from_scene(s));
      std::mt19937_64 rng(12);
      dem::populate(sys, s, rng);
      sys.threads       = threads;
      sys.overlap_limit = 0.5;
      sys.initialise();
      sys.speed_limit = dem::settling_speed_limit(s);
      test::run_for(sys, 0.05);
      sys.speed_limit = 0;
      sys.start_shearing();
      test::run_for(sys, 0.01);
      const long long builds_before = sys.list.builds;
      sys.skin                      = 10 * s.dem.skin;
      std::size_t touching          = 0;
      for (int step = 0; step < 300; ++step)
        {
          const auto fault = sys.advance(1);
          INFO(fault.message);
          REQUIRE_FALSE(fault);
          const auto &p      = sys.particles;
          const auto  listed = listed_pairs(sys);
          for (std::size_t i = 0; i < p.n_mobile; ++i)
            for (std::size_t j = 0; j < p.n_total; ++j)
              {
                if (source_of(sys, j) == i)
                  continue;
                const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j],
                             dz      = p.z[i] - p.z[j];
                const double contact = p.radius[i] + p.radius[j];
                if (!(dx * dx + dy * dy + dz * dz < contact * contact))
                  continue;
                ++touching;
                INFO(threads << " threads, step " << step << ": particles "
                             << p.id[i] << " and " << p.id[source_of(sys, j)]);
                REQUIRE(std::binary_search(listed.begin(),
                                           listed.end(),
                                           pair_of(sys, i, j)));
              }
        }
      CHECK(touching > 300 * 50);             // contacts to check at every step
      CHECK(sys.list.builds > builds_before); // rebuilt with the new skin
      CHECK(sys.list.skin == sys.skin);
    }
}

TEST_CASE("neighbour list: a checkpoint keeps the skin its list was built with",
          "[dem][list][resume]")
{
  Scene s                 = test::free_space_scene();
  s.geometry.type         = GeometryType::split_bottom;
  s.geometry.sector_angle = 30;
  s.geometry.fill_height  = 0.005;
  s.particles.number      = 100;
  s.dem.skin              = 1e-4;
  dem::System     sys(s, dem::Geometry::from_scene(s));
  std::mt19937_64 rng(5);
  dem::populate(sys, s, rng);
  sys.initialise();
  REQUIRE(sys.list.skin == 1e-4);
  const std::string path = test::temp_dir("list_skin") + "/checkpoint.h5";
  dem::write_checkpoint(path, sys, dem::RunClock{}, rng, "test");
  // Resumed with a larger skin: the list, and the criterion, keep the old one.
  Scene larger    = s;
  larger.dem.skin = 3e-4;
  dem::System     resumed(larger, dem::Geometry::from_scene(larger));
  dem::RunClock   clock;
  std::mt19937_64 rng2;
  dem::read_checkpoint(path, resumed, clock, rng2);
  CHECK(resumed.skin == 3e-4);
  CHECK(resumed.list.skin == 1e-4);
  CHECK(resumed.list.partner == sys.list.partner);
  for (std::size_t i = 0; i < sys.particles.n_total; ++i)
    CHECK(resumed.particles.half_skin[i] == sys.particles.half_skin[i]);
}
