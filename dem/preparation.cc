#include "dem/preparation.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <unordered_map>

#include "common/contact_law.h"
#include "common/errors.h"
#include "common/lammps_dump.h"

namespace shearband::dem
{

  namespace
  {

    struct Glued
    {
      double x, y, z, a;
      Motion motion;
    };

    // Glued particles: random sequential adsorption of spheres centred on the
    // wall surfaces until `coverage` of the area is covered (or the surface
    // jams). The bumps placed (and in a periodic sector their images at +-Phi)
    // sit in a hash grid of cells of 2 a_max, so a trial is compared with its
    // neighbours only: a wall then costs the trials, not trials x bumps.
    class WallRoughness
    {
    public:
      WallRoughness(const Geometry           &geo,
                    const RadiusDistribution &radii,
                    double                    a_max,
                    std::mt19937_64          &rng)
        : geo_(geo)
        , radii_(radii)
        , rng_(rng)
        , cell_(2 * a_max)
      {}

      template <class Sample>
      void
      cover(double area, double coverage, Sample sample)
      {
        double    covered = 0;
        long long misses  = 0;
        while (covered < coverage * area && misses < 20000)
          {
            Glued g = sample();
            if (fits(g))
              {
                place(g);
                covered += pi * g.a * g.a;
                misses = 0;
              }
            else
              ++misses;
          }
      }
      std::vector<Glued> placed;
      double
      uniform(double lo, double hi)
      {
        return std::uniform_real_distribution<double>(lo, hi)(rng_);
      }
      double
      radius()
      {
        return radii_(rng_);
      }

    private:
      struct Sphere
      {
        double x, y, z, a;
      };

      long
      cell_of(double c) const
      {
        return long(std::floor(c / cell_));
      }
      static std::uint64_t
      key(long ix, long iy, long iz)
      {
        constexpr long bias = 1L << 20, mask = (1L << 21) - 1;
        return (std::uint64_t((ix + bias) & mask) << 42) |
               (std::uint64_t((iy + bias) & mask) << 21) |
               std::uint64_t((iz + bias) & mask);
      }

      // The bump and its images at +-Phi, each in the cell of its centre.
      void
      place(const Glued &g)
      {
        placed.push_back(g);
        a_max_placed_ = std::max(a_max_placed_, g.a);
        for (int image = 0; image < (geo_.periodic_sector ? 3 : 1); ++image)
          {
            double ox = g.x, oy = g.y;
            if (image > 0)
              {
                const double ang = image == 1 ? geo_.sector : -geo_.sector;
                ox               = std::cos(ang) * g.x - std::sin(ang) * g.y;
                oy               = std::sin(ang) * g.x + std::cos(ang) * g.y;
              }
            grid_[key(cell_of(ox), cell_of(oy), cell_of(g.z))].push_back(
              {ox, oy, g.z, g.a});
          }
      }

      bool
      fits(const Glued &g) const
      {
        // Cells within g.a + the largest radius placed (2 a_max: one cell).
        const long reach =
          std::max(1L, long(std::ceil((g.a + a_max_placed_) / cell_)));
        const long ix = cell_of(g.x), iy = cell_of(g.y), iz = cell_of(g.z);
        for (long i = ix - reach; i <= ix + reach; ++i)
          for (long j = iy - reach; j <= iy + reach; ++j)
            for (long k = iz - reach; k <= iz + reach; ++k)
              {
                const auto cell = grid_.find(key(i, j, k));
                if (cell == grid_.end())
                  continue;
                for (const Sphere &o : cell->second)
                  {
                    const double dx = g.x - o.x, dy = g.y - o.y, dz = g.z - o.z,
                                 s = g.a + o.a;
                    if (dx * dx + dy * dy + dz * dz < s * s)
                      return false;
                  }
              }
        return true;
      }
      const Geometry                                        &geo_;
      const RadiusDistribution                              &radii_;
      std::mt19937_64                                       &rng_;
      const double                                           cell_;
      double                                                 a_max_placed_ = 0;
      std::unordered_map<std::uint64_t, std::vector<Sphere>> grid_;
    };

    std::vector<Glued>
    make_glued(const Scene              &scene,
               const Geometry           &geo,
               const RadiusDistribution &radii,
               std::mt19937_64          &rng)
    {
      WallRoughness wall(geo, radii, scene.particles.radius_max, rng);
      if (!geo.ring())
        return {};
      const double cover = scene.geometry.wall_coverage;
      const double phi = geo.sector, h_wall = 1.25 * geo.fill_height;
      const double rmax = scene.particles.radius_max;
      // Bottom: uniform in area over the annulus sector. A split bottom leaves
      // a gap of 2 a_max between the surfaces of the resting and the rotating
      // bumps, so no particle on the floor can be pinched between the two (a
      // real split is a gap).
      if (geo.bottom != BottomType::free)
        {
          const double area =
            0.5 * phi * (geo.r_out * geo.r_out - geo.r_in * geo.r_in);
          wall.cover(area, cover, [&] {
            Glued g{};
            for (;;)
              {
                g.a            = wall.radius();
                const double r = std::sqrt(
                  wall.uniform(geo.r_in * geo.r_in, geo.r_out * geo.r_out));
                const double ang = wall.uniform(0, phi);
                g.x              = r * std::cos(ang);
                g.y              = r * std::sin(ang);
                g.z              = 0;
                if (r < geo.r_in + g.a || r > geo.r_out - g.a)
                  continue;
                const bool split = geo.type == GeometryType::split_bottom &&
                                   geo.bottom == BottomType::split;
                if (split && std::abs(r - geo.r_split) < g.a + rmax)
                  continue;
                g.motion = split && r > geo.r_split ? Motion::wall_rotating :
                                                      Motion::wall_static;
                return g;
              }
          });
        }
      auto cylinder = [&](double radius, Motion motion) {
        wall.cover(phi * radius * h_wall, cover, [&] {
          Glued g{};
          g.a              = wall.radius();
          const double ang = wall.uniform(0, phi);
          g.x              = radius * std::cos(ang);
          g.y              = radius * std::sin(ang);
          // The lowest wall bumps stay 2 a_max above the bottom bumps: a
          // particle in the corner touches bumps of one wall only, so it is
          // neither pinched between a turning wall and a resting bottom nor
          // wedged between two bumps under load.
          g.z      = wall.uniform(3 * rmax + g.a, h_wall);
          g.motion = motion;
          return g;
        });
      };
      cylinder(geo.r_in, Motion::wall_static);
      cylinder(geo.r_out, Motion::wall_rotating);
      // Resting bumps first, then the turning ones, each in placement order:
      // the glue thread rewrites the turning ones every step
      // (System::set_glued_kinematics), and a cache line shared with a resting
      // bump that another thread's rows read moved between the cores every step
      // (the random floor order interleaves the two).
      std::stable_partition(wall.placed.begin(),
                            wall.placed.end(),
                            [](const Glued &g) {
                              return g.motion != Motion::wall_rotating;
                            });
      return wall.placed;
    }

    // Candidate centres on a face-centred cubic lattice of nearest-neighbour
    // distance s (square layers of spacing s, each offset by (s/2, s/2), s/sqrt
    // 2 apart): the densest simple insertion, so the settling fall is short.
    // The sites of lattice layer `layer` (z = z0 + layer s / sqrt 2; odd layers
    // offset by s/2).
    std::vector<std::array<double, 3>>
    layer_sites(const Geometry &geo, double s, double z0, int layer)
    {
      std::vector<std::array<double, 3>> sites;
      const double                       layer_height = s / std::sqrt(2.0);
      const double z = z0 + layer * layer_height, half = 0.5 * s;
      if (geo.ring())
        {
          const double lo =
            geo.periodic_sector && geo.sector <= 3.14159265358979 / 2 ?
              0.0 :
              -geo.r_out;
          const double offset = (layer % 2) * half;
          for (double x = lo + half + offset; x < geo.r_out; x += s)
            for (double y = -geo.r_out + half + offset; y < geo.r_out; y += s)
              {
                const double r = std::hypot(x, y);
                // One full spacing from the cylinders: their glued particles
                // reach in by a_max.
                if (r < geo.r_in + s || r > geo.r_out - s)
                  continue;
                double ang = std::atan2(y, x);
                if (ang < 0)
                  ang += 2 * 3.14159265358979323846;
                if (ang >= geo.sector ||
                    geo.distance_to_periodic_planes(x, y) < half)
                  continue;
                sites.push_back({x, y, z});
              }
        }
      else
        {
          const int nx    = std::max(1, int(geo.lx / s)),
                    ny    = std::max(1, int(geo.ly / s));
          const double hx = geo.lx / nx, hy = geo.ly / ny,
                       offset = (layer % 2) * 0.5;
          for (int i = 0; i < nx; ++i)
            for (int j = 0; j < ny; ++j)
              sites.push_back(
                {(i + 0.5 + offset) * hx, (j + 0.5 + offset) * hy, z});
        }
      return sites;
    }

    // The layers `count` sites need; refuses a count whose column would rise
    // above the cell's ceiling (Geometry::z_ceiling), before anything is
    // allocated.
    int
    lattice_layers(const Scene    &scene,
                   const Geometry &geo,
                   double          s,
                   double          z0,
                   long long       count)
    {
      const std::size_t per_layer = std::min(layer_sites(geo, s, z0, 0).size(),
                                             layer_sites(geo, s, z0, 1).size());
      if (per_layer == 0)
        throw InputError(scene.file,
                         "geometry/sector angle",
                         "the sector is too narrow for one particle");
      const long long layers =
        (count + (long long)per_layer - 1) / (long long)per_layer;
      const double top = z0 + double(layers - 1) * s / std::sqrt(2.0) +
                         scene.particles.radius_max;
      if (top > geo.z_ceiling)
        {
          const long long fit =
            (long long)per_layer *
            (long long)((geo.z_ceiling - z0 - scene.particles.radius_max) /
                          (s / std::sqrt(2.0)) +
                        1);
          throw InputError(
            scene.file,
            "particles/number",
            std::to_string(count) +
              " particles do not fit this cell: on the insertion lattice (" +
              std::to_string(per_layer) + " per layer) they would reach z = " +
              std::to_string(top) + " m, above the cell's ceiling of " +
              std::to_string(geo.z_ceiling) + " m; at most " +
              std::to_string(fit) +
              " fit (raise geometry/fill height, or 0 = as many as fill it)");
        }
      return int(layers);
    }

    std::vector<std::array<double, 3>>
    lattice(const Geometry &geo,
            double          s,
            double          z0,
            long long       count,
            int             layers)
    {
      std::vector<std::array<double, 3>> sites;
      sites.reserve(std::size_t(count));
      for (int layer = 0; layer < layers && (long long)sites.size() < count;
           ++layer)
        for (const auto &site : layer_sites(geo, s, z0, layer))
          {
            sites.push_back(site);
            if ((long long)sites.size() == count)
              break;
          }
      return sites;
    }

    // The engine's memory per particle, an upper estimate: the particle arrays
    // (18 doubles and the id), the neighbour list and cell grid, the threads'
    // force buffers, and with friction the tangential springs of its contacts.
    double
    bytes_per_particle(const Scene &scene)
    {
      return 512.0 + (scene.contact.friction > 0 ?
                        Particles::spring_slots * 4.0 * 8.0 :
                        0.0);
    }

    // The memory this process may use: the physical memory, or a lower
    // address-space limit.
    double
    usable_memory_bytes()
    {
      double bytes =
        double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
      rlimit limit{};
      if (getrlimit(RLIMIT_AS, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY)
        bytes = std::min(bytes, double(limit.rlim_cur));
      return bytes;
    }

    void
    check_memory(const Scene       &scene,
                 long long          particles,
                 const std::string &entry,
                 const std::string &file)
    {
      const double need = double(particles) * bytes_per_particle(scene),
                   have = usable_memory_bytes();
      if (need > have)
        {
          char what[320];
          std::snprintf(
            what,
            sizeof what,
            "%lld particles need about %.3g GB (%.0f bytes each), more than the %.3g GB this process may use",
            particles,
            need / 1e9,
            bytes_per_particle(scene),
            have / 1e9);
          throw InputError(file, entry, what);
        }
    }

  } // namespace

  double
  settling_speed_limit(const Scene &scene)
  {
    const auto  &pp    = scene.particles;
    const double m_max = sphere_mass(pp.radius_max, pp.density);
    // An impact at v on a wall or a heavy neighbour overlaps by v sqrt(m/k):
    // keep it at 2 % of the smallest radius, well inside the 5 % guard.
    return 0.02 * pp.radius_min *
           std::sqrt(scene.contact.normal_stiffness / m_max);
  }

  long long
  mobile_count_for_fill_height(const Scene &scene)
  {
    const auto              &g  = scene.geometry;
    const auto              &pp = scene.particles;
    const RadiusDistribution radii(pp.radius_min,
                                   pp.radius_max,
                                   pp.mean_radius);
    const double             sector = g.sector_angle * pi / 180.0;
    const double             volume =
      g.type == GeometryType::box ?
                    g.box_lx * g.box_ly * g.fill_height :
                    0.5 * sector *
          (g.outer_radius * g.outer_radius - g.inner_radius * g.inner_radius) *
          g.fill_height;
    return (long long)std::llround(0.6 * volume /
                                   (4.0 / 3.0 * pi * radii.mean_cube()));
  }

  std::vector<DumpParticle>
  read_lammps_dump(const std::string &path)
  {
    // The general reader (common/lammps_dump.h: any column order, radius or
    // diameter, scaled coordinates, gzip); the last snapshot is the initial
    // state.
    const std::string entry     = "particles/initial file";
    const auto        snapshots = lammps::read_dump_file(path, entry);
    const auto        p = lammps::particles_of(snapshots.back(), path, entry);
    if (p.size() == 0)
      throw InputError(path, entry, "the last snapshot has no atoms");
    std::vector<DumpParticle> out;
    out.reserve(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      out.push_back({p.id[i],
                     p.position[3 * i],
                     p.position[3 * i + 1],
                     p.position[3 * i + 2],
                     p.radius[i],
                     p.velocity[3 * i],
                     p.velocity[3 * i + 1],
                     p.velocity[3 * i + 2]});
    std::sort(out.begin(),
              out.end(),
              [](const DumpParticle &a, const DumpParticle &b) {
                return a.id < b.id;
              });
    for (std::size_t i = 1; i < out.size(); ++i)
      if (out[i].id == out[i - 1].id)
        throw InputError(path,
                         entry,
                         "the last snapshot has particle id " +
                           std::to_string(out[i].id) + " twice");
    return out;
  }

  void
  populate(System &system, const Scene &scene, std::mt19937_64 &rng)
  {
    const auto              &pp  = scene.particles;
    const Geometry          &geo = system.geometry;
    const RadiusDistribution radii(pp.radius_min,
                                   pp.radius_max,
                                   pp.mean_radius);
    const std::vector<Glued> glued = make_glued(scene, geo, radii, rng);

    struct Mobile
    {
      double x, y, z, a, vx, vy, vz;
    };
    std::vector<Mobile> mobile;
    if (!pp.initial_file.empty())
      {
        for (const auto &d : read_lammps_dump(pp.initial_file))
          mobile.push_back({d.x, d.y, d.z, d.radius, d.vx, d.vy, d.vz});
        check_memory(scene,
                     (long long)(mobile.size() + glued.size()),
                     "particles/initial file",
                     pp.initial_file);
        for (const auto &m : mobile)
          if (geo.outside(m.x, m.y, m.z, m.a))
            throw InputError(pp.initial_file,
                             "particles/initial file",
                             "a particle lies outside the scene's geometry");
      }
    else
      {
        const long long n =
          pp.number > 0 ? pp.number : mobile_count_for_fill_height(scene);
        const std::string entry =
          pp.number > 0 ? "particles/number" : "geometry/fill height";
        check_memory(scene, n + (long long)glued.size(), entry, scene.file);
        const double spacing = 2.0 * pp.radius_max * 1.05;
        const double z0 =
          (geo.ring() && geo.bottom != BottomType::free ? 2.0 : 1.0) *
          pp.radius_max * 1.05;
        const int layers = lattice_layers(scene, geo, spacing, z0, n);
        mobile.reserve(std::size_t(n));
        for (const auto &s : lattice(geo, spacing, z0, n, layers))
          mobile.push_back({s[0], s[1], s[2], radii(rng), 0, 0, 0});
      }

    auto &p    = system.particles;
    p.n_mobile = mobile.size();
    p.n_real   = mobile.size() + glued.size();
    p.resize_total(p.n_real);
    for (std::size_t i = 0; i < mobile.size(); ++i)
      {
        const auto &m     = mobile[i];
        p.x[i]            = m.x;
        p.y[i]            = m.y;
        p.z[i]            = m.z;
        p.radius[i]       = m.a;
        p.vx[i]           = m.vx;
        p.vy[i]           = m.vy;
        p.vz[i]           = m.vz;
        const double mass = sphere_mass(m.a, pp.density);
        p.inv_mass[i]     = 1.0 / mass;
        p.inv_inertia[i]  = 1.0 / (0.4 * mass * m.a * m.a);
        p.id[i]           = std::int64_t(i);
        p.motion[i]       = Motion::mobile;
      }
    p.glue_r.assign(glued.size(), 0.0);
    p.glue_phi.assign(glued.size(), 0.0);
    for (std::size_t g = 0; g < glued.size(); ++g)
      {
        const std::size_t k = mobile.size() + g;
        p.x[k]              = glued[g].x;
        p.y[k]              = glued[g].y;
        p.z[k]              = glued[g].z;
        p.radius[k]         = glued[g].a;
        p.id[k]             = std::int64_t(k);
        p.motion[k]         = glued[g].motion;
        p.glue_r[g]         = std::hypot(glued[g].x, glued[g].y);
        p.glue_phi[g]       = std::atan2(glued[g].y, glued[g].x);
        if (p.glue_phi[g] < 0)
          p.glue_phi[g] += 2 * pi;
      }
    p.allocate_springs();
  }

} // namespace shearband::dem
