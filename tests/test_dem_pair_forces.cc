// The frictionless force pass (dem/pair_forces.h: blocks of rows, the square
// roots in vector lanes) against the plain loop of DESIGN.md's contact law over
// the same list, row by row in the list's order: the same bits, in rows that
// span blocks, in a row longer than a block, in dense and in loose packings;
// and a pass over a range of rows or over listed ones, in any order.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "dem/pair_forces.h"
#include "dem_fixtures.h"

using namespace shearband;

namespace
{

  // One pass of the normal contact forces over the rows in `order`, pair by
  // pair as touching() and normal_force() define them, with the reaction on j
  // at once and the row's sum at the end of its row; and the pass's worst
  // overlap.
  struct Reference
  {
    std::vector<double> fx, fy, fz;
    double              worst = 0;
  };

  Reference
  reference_forces(const dem::System              &sys,
                   const std::vector<std::size_t> &order)
  {
    const auto  &p = sys.particles;
    const auto  &l = sys.list;
    Reference    out{std::vector<double>(p.n_total, 0.0),
                  std::vector<double>(p.n_total, 0.0),
                  std::vector<double>(p.n_total, 0.0)};
    const double kn = sys.contact.kn, gn = sys.contact.gamma_n;
    for (const std::size_t i : order)
      {
        double fxi = 0, fyi = 0, fzi = 0;
        for (auto k = l.row_start[i]; k < l.row_start[i + 1]; ++k)
          {
            const std::uint32_t j = l.partner[k];
            dem::PairGeometry   g;
            if (!dem::touching(p.x[i] - p.x[j],
                               p.y[i] - p.y[j],
                               p.z[i] - p.z[j],
                               p.radius[i] + p.radius[j],
                               g))
              continue;
            const double vn = (p.vx[i] - p.vx[j]) * g.nx +
                              (p.vy[i] - p.vy[j]) * g.ny +
                              (p.vz[i] - p.vz[j]) * g.nz;
            const double fn = dem::normal_force(kn, gn, g.delta, vn);
            const double fx = fn * g.nx, fy = fn * g.ny, fz = fn * g.nz;
            fxi += fx;
            fyi += fy;
            fzi += fz;
            out.fx[j] -= fx;
            out.fy[j] -= fy;
            out.fz[j] -= fz;
            out.worst =
              std::max(out.worst, g.delta / std::min(p.radius[i], p.radius[j]));
          }
        out.fx[i] += fxi;
        out.fy[i] += fyi;
        out.fz[i] += fzi;
      }
    return out;
  }

  std::vector<std::size_t>
  all_rows(const dem::System &sys)
  {
    std::vector<std::size_t> rows(sys.particles.n_mobile);
    for (std::size_t i = 0; i < rows.size(); ++i)
      rows[i] = i;
    return rows;
  }

  // Straight onto the partner, as one thread's pass does without ghosts.
  struct DirectReactions
  {
    double *fx, *fy, *fz;
    void
    add(std::size_t j, double rx, double ry, double rz, double, double, double)
    {
      fx[j] -= rx;
      fy[j] -= ry;
      fz[j] -= rz;
    }
  };

  // A dense cluster with a row longer than a block, and a loose lattice.
  void
  add_cluster_and_lattice(dem::System &sys)
  {
    std::mt19937_64                        rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    const double                           c = 0.5; // far from the walls
    // A big sphere and 1,400 small ones in a shell around it, touching it or
    // within its reach, each other too: the big one's row holds hundreds.
    test::add_mobile(sys, c, c, c, 10e-3, 2500);
    for (int k = 0; k < 1400; ++k)
      {
        double       dx = u(rng), dy = u(rng), dz = u(rng);
        const double len = std::sqrt(dx * dx + dy * dy + dz * dz);
        const double r   = 10.9e-3 + 0.4e-3 * (u(rng) + 1) / 2;
        test::add_mobile(sys,
                         c + r * dx / len,
                         c + r * dy / len,
                         c + r * dz / len,
                         1e-3 * (1 + 0.2 * u(rng)),
                         2500,
                         0.01 * u(rng),
                         0.01 * u(rng),
                         0.01 * u(rng));
      }
    // And a loose lattice beside it, spacing 2.02 a jittered by 0.02 a, where
    // few listed pairs touch (the pass writes its list of touching pairs with
    // a branch there).
    for (int ix = 0; ix < 8; ++ix)
      for (int iy = 0; iy < 8; ++iy)
        for (int iz = 0; iz < 8; ++iz)
          test::add_mobile(sys,
                           0.3 + 2.02e-3 * ix + 2e-5 * u(rng),
                           0.3 + 2.02e-3 * iy + 2e-5 * u(rng),
                           0.3 + 2.02e-3 * iz + 2e-5 * u(rng),
                           1e-3,
                           2500,
                           0.01 * u(rng),
                           0.01 * u(rng),
                           0.01 * u(rng));
  }

} // namespace

TEST_CASE("frictionless force pass: the plain loop's bits, across blocks and "
          "in a row longer than a block",
          "[dem][contact]")
{
  Scene s                = test::free_space_scene();
  s.particles.radius_max = 10e-3;
  s.dem.overlap_limit    = 1e9; // the cluster below overlaps on purpose
  dem::System sys(s, dem::Geometry::from_scene(s));
  add_cluster_and_lattice(sys);
  test::finish(sys); // the list, then one serial pass of the forces
  const auto &p       = sys.particles;
  std::size_t longest = 0, touching = 0;
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    longest =
      std::max<std::size_t>(longest,
                            sys.list.row_start[i + 1] - sys.list.row_start[i]);
  const Reference want = reference_forces(sys, all_rows(sys));
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    touching += want.fx[i] != 0;
  INFO("longest row " << longest << ", " << p.n_mobile << " rows");
  REQUIRE(longest > 512); // a row longer than a block
  REQUIRE(touching > 1000);
  std::size_t loose_rows = 0, loose_pairs = 0, loose_touching = 0;
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    if (p.x[i] < 0.4)
      for (auto k = sys.list.row_start[i]; k < sys.list.row_start[i + 1]; ++k)
        {
          const auto   j  = sys.list.partner[k];
          const double dx = p.x[i] - p.x[j], dy = p.y[i] - p.y[j],
                       dz = p.z[i] - p.z[j], sum = p.radius[i] + p.radius[j];
          loose_rows += k == sys.list.row_start[i];
          ++loose_pairs;
          loose_touching += dx * dx + dy * dy + dz * dz < sum * sum;
        }
  INFO("loose lattice: " << loose_rows << " rows, " << loose_touching << " of "
                         << loose_pairs << " listed pairs touch");
  REQUIRE(loose_rows > 128);                 // blocks of the gas alone
  REQUIRE(2 * loose_touching < loose_pairs); // few touch
  std::size_t differ = 0;
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    differ +=
      p.fx[i] != want.fx[i] || p.fy[i] != want.fy[i] || p.fz[i] != want.fz[i];
  CHECK(differ == 0);
  CHECK(sys.peak_overlap == want.worst);
}

TEST_CASE("frictionless force pass: a range of rows and listed rows in any "
          "order give the plain loop's bits in that order",
          "[dem][contact]")
{
  Scene s                = test::free_space_scene();
  s.particles.radius_max = 10e-3;
  s.dem.overlap_limit    = 1e9;
  const auto  geo        = dem::Geometry::from_scene(s);
  dem::System sys(s, geo);
  add_cluster_and_lattice(sys);
  test::finish(sys);
  auto                &p = sys.particles;
  const dem::ForceStep step{sys.contact,
                            {geo.ring(), geo.r_in, geo.r_out},
                            1e-6};
  const std::size_t    n    = p.n_mobile;
  auto                 zero = [&] {
    std::fill(p.fx.begin(), p.fx.end(), 0.0);
    std::fill(p.fy.begin(), p.fy.end(), 0.0);
    std::fill(p.fz.begin(), p.fz.end(), 0.0);
  };
  auto differing = [&](const Reference &want) {
    std::size_t differ = 0;
    for (std::size_t i = 0; i < n; ++i)
      differ +=
        p.fx[i] != want.fx[i] || p.fy[i] != want.fy[i] || p.fz[i] != want.fz[i];
    return differ;
  };
  const DirectReactions reactions{p.fx.data(), p.fy.data(), p.fz.data()};

  // The middle third as a range, then the other rows listed, backwards: the
  // long row and both packings go through the listed path.
  std::vector<std::size_t>   order;
  std::vector<std::uint32_t> listed;
  for (std::size_t i = n / 3; i < 2 * n / 3; ++i)
    order.push_back(i);
  for (std::size_t i = n; i-- > 0;)
    if (i < n / 3 || i >= 2 * n / 3)
      {
        order.push_back(i);
        listed.push_back(std::uint32_t(i));
      }
  zero();
  dem::WorstOverlap overlap;
  dem::pair_forces<false>(p,
                          sys.list,
                          step,
                          dem::RowRange{n / 3, 2 * n / 3 - n / 3},
                          reactions,
                          overlap);
  dem::pair_forces<false>(p,
                          sys.list,
                          step,
                          dem::RowList{listed.data(), listed.size()},
                          reactions,
                          overlap);
  const Reference want = reference_forces(sys, order);
  CHECK(differing(want) == 0);
  CHECK(overlap.worst == want.worst);

  // The order is part of the answer: summed in the other order, some bits
  // differ (else this test could not tell a reordered pass).
  zero();
  dem::WorstOverlap forwards;
  dem::pair_forces<false>(
    p, sys.list, step, dem::RowRange{0, n}, reactions, forwards);
  CHECK(differing(want) > 0);
  CHECK(differing(reference_forces(sys, all_rows(sys))) == 0);
}
