#include "dem/parameters.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "common/contact_law.h"

namespace shearband::dem
{
  namespace
  {

    // geometry/box size: "Lx, Ly".
    Parameter
    box_size()
    {
      Parameter p{
        "geometry/box size",
        "two real numbers > 0 separated by a comma, \"Lx, Ly\"",
        "Periodic lengths Lx, Ly of the box in x and y (geometry/type = box) [m]"};
      p.match = [](const std::string &v) {
        const auto parts = list_elements(v);
        double     x;
        return parts.size() == 2 &&
               std::all_of(parts.begin(), parts.end(), [&](const auto &s) {
                 return parse_real(s, x) && positive().contains(x);
               });
      };
      p.get = [](const Scene &s) {
        return exact_text(s.geometry.box_lx) + ", " +
               exact_text(s.geometry.box_ly);
      };
      p.set = [](Scene &s, const std::string &v) {
        const auto parts = split_at(v, ',');
        parse_real(parts.at(0), s.geometry.box_lx);
        parse_real(parts.at(1), s.geometry.box_ly);
      };
      return p;
    }

    void
    declare_entries(ParameterTable &t)
    {
      t.add(selection<GeometryType>(
        "geometry/type",
        SCENE_FIELD(geometry.type),
        {{"split_bottom", GeometryType::split_bottom},
         {"couette", GeometryType::couette},
         {"box", GeometryType::box}},
        "Cell: split_bottom (ring cell with a bottom split at the split radius; the outer "
        "cylinder and the bottom ring outside the split rotate), couette (annular cell, the "
        "outer cylinder rotates, no split), box (periodic in x and y, flat wall at z = 0) [-]"));
      t.add(real("geometry/inner radius",
                 SCENE_FIELD(geometry.inner_radius),
                 positive(),
                 "Radius R_i of the inner cylinder, at rest [m]"));
      t.add(real(
        "geometry/split radius",
        SCENE_FIELD(geometry.split_radius),
        positive(),
        "Radius R_s where the bottom is split (split_bottom): the disk inside is at "
        "rest, the ring outside rotates with the outer cylinder [m]"));
      t.add(real("geometry/outer radius",
                 SCENE_FIELD(geometry.outer_radius),
                 positive(),
                 "Radius R_o of the outer, rotating cylinder [m]"));
      t.add(real(
        "geometry/fill height",
        SCENE_FIELD(geometry.fill_height),
        positive(),
        "Height H of the granular layer; sets the number of particles when "
        "particles/number is 0 [m]"));
      t.add(real(
        "geometry/sector angle",
        SCENE_FIELD(geometry.sector_angle),
        open_closed(0, 360),
        "Opening angle of the simulated sector of the ring, rotationally periodic; "
        "360 = the full ring [degrees]"));
      t.add(box_size());
      t.add(selection<BottomType>(
        "geometry/bottom",
        SCENE_FIELD(geometry.bottom),
        {{"split", BottomType::split},
         {"rough", BottomType::rough},
         {"free", BottomType::free}},
        "Bottom: split (split_bottom only: at rest inside the split radius, rotating outside), "
        "rough (at rest, roughened by glued particles), free (traction free) [-]"));
      t.add(real(
        "geometry/wall coverage",
        SCENE_FIELD(geometry.wall_coverage),
        closed(0, 1),
        "Area fraction of the walls covered by glued particles that roughen "
        "them [-]"));
      t.add(integer(
        "particles/number",
        SCENE_FIELD(particles.number),
        0,
        no_limit,
        "Number of mobile particles; 0 = a volume fraction of 0.6 of the "
        "sector up to geometry/fill height (the frictionless spheres of the "
        "bundled ring scenes settle denser and fill about 6 % less; compare "
        "reports the height a run filled, summary.json dem.fill_height) [-]"));
      t.add(real(
        "particles/mean radius",
        SCENE_FIELD(particles.mean_radius),
        positive(),
        "Mean particle radius a (d = 2a is the length unit of averaging and "
        "skin) [m]"));
      t.add(real(
        "particles/radius min",
        SCENE_FIELD(particles.radius_min),
        positive(),
        "Smallest particle radius; the contact of two such particles must not be "
        "overdamped [m]"));
      t.add(real("particles/radius max",
                 SCENE_FIELD(particles.radius_max),
                 positive(),
                 "Largest particle radius [m]"));
      t.add(real("particles/density",
                 SCENE_FIELD(particles.density),
                 positive(),
                 "Material density rho_p of the particles [kg/m^3]"));
      t.add(text(
        "particles/initial file",
        SCENE_FIELD(particles.initial_file),
        "LAMMPS text dump to start from, plain or gzip, its last snapshot "
        "('ITEM: ATOMS' in any column order with id, x y z (or xu yu zu, xs ys zs), "
        "radius or diameter, optionally vx vy vz), relative to the working "
        "directory; empty = generate the particles and let them settle [path]",
        TextKind::file));
      t.add(real(
        "particles/settle energy fraction",
        SCENE_FIELD(particles.settle_energy_fraction),
        positive(),
        "Settling ends when the kinetic energy per particle falls below this "
        "fraction of m g d of a mean particle [-]"));
      t.add(real("particles/settle max time",
                 SCENE_FIELD(particles.settle_max_time),
                 positive(),
                 "Longest simulated settling time before shearing starts [s]"));
      t.add(real(
        "contact/normal stiffness",
        SCENE_FIELD(contact.normal_stiffness),
        positive(),
        "Normal spring stiffness k of the linear spring-dashpot contact [N/m]"));
      t.add(real(
        "contact/normal damping",
        SCENE_FIELD(contact.normal_damping),
        non_negative(),
        "Normal viscous damping gamma_n; must leave the contact of two smallest "
        "particles underdamped [kg/s]"));
      t.add(real(
        "contact/friction",
        SCENE_FIELD(contact.friction),
        non_negative(),
        "Coulomb friction coefficient mu; 0 = frictionless (no tangential springs, "
        "no rotations) [-]"));
      t.add(real(
        "contact/tangential stiffness",
        SCENE_FIELD(contact.tangential_stiffness),
        non_negative(),
        "Tangential spring stiffness k_t (used only with friction > 0); 0 = 2/7 of "
        "contact/normal stiffness [N/m]"));
      t.add(real(
        "contact/tangential damping",
        SCENE_FIELD(contact.tangential_damping),
        non_negative(),
        "Tangential viscous damping gamma_t (used only with friction > 0) [kg/s]"));
      t.add(real(
        "drive/rotation rate",
        SCENE_FIELD(drive.rotation_rate),
        any_real(),
        "Rotation frequency f_o of the outer cylinder and the outer bottom ring; "
        "Omega = 2 pi f_o [1/s]"));
      t.add(real(
        "dem/time step",
        SCENE_FIELD(dem.time_step),
        non_negative(),
        "Time step; 0 = t_c/50 with t_c the contact duration of two particles of "
        "the mean radius; more than t_c/10 is refused [s]"));
      t.add(real("dem/end time",
                 SCENE_FIELD(dem.end_time),
                 non_negative(),
                 "Simulated shearing time after the preparation [s]"));
      t.add(real("dem/gravity",
                 SCENE_FIELD(dem.gravity),
                 non_negative(),
                 "Gravitational acceleration, along -z [m/s^2]"));
      t.add(real(
        "dem/checkpoint interval",
        SCENE_FIELD(dem.checkpoint_interval),
        non_negative(),
        "Simulated time between checkpoints (the whole state, for --resume); 0 = "
        "only at the end [s]"));
      t.add(real(
        "dem/snapshot interval",
        SCENE_FIELD(dem.snapshot_interval),
        non_negative(),
        "Simulated time between particle snapshots (the input of averaging); 0 = "
        "none [s]"));
      t.add(real(
        "dem/vtu interval",
        SCENE_FIELD(dem.vtu_interval),
        non_negative(),
        "Simulated time between VTU files for visualisation; 0 = none [s]"));
      t.add(integer(
        "dem/seed",
        SCENE_FIELD(dem.seed),
        0,
        no_limit,
        "Seed of the random number generator (particle generation) [-]"));
      t.add(integer(
        "dem/threads",
        SCENE_FIELD(dem.threads),
        1,
        4096,
        "Threads of the DEM engine; the command line's --threads overrides "
        "it [-]"));
      t.add(
        real("dem/skin",
             SCENE_FIELD(dem.skin),
             non_negative(),
             "Verlet skin of the neighbour lists: each particle's half skin is "
             "half of it, or more for one that moved far since the last build; "
             "0 = 0.1 mean diameter [m]"));
      t.add(real(
        "dem/overlap limit",
        SCENE_FIELD(dem.overlap_limit),
        open_closed(0, 1),
        "An overlap above this fraction of the smaller radius stops the run "
        "(time step too large or stiffness too small for the load) [-]"));
      t.add(
        integer("dem/sort interval",
                SCENE_FIELD(dem.sort_interval),
                1,
                no_limit,
                "Time steps between re-sorting the particles by cell [steps]"));
      t.add(selection<LoadBalance>(
        "dem/load balance",
        SCENE_FIELD(dem.load_balance),
        {{"fixed", LoadBalance::fixed}, {"adaptive", LoadBalance::adaptive}},
        "How the threads share the particles: fixed (by counted work, set at each list build; runs with "
        "the same thread count are bitwise identical) or adaptive (each list build moves work towards "
        "the threads that ran faster since the last one, for cores of unequal speed, as on shared "
        "virtual machines; runs agree to round-off only) [-]"));
      t.add(real("dem/progress interval",
                 SCENE_FIELD(dem.progress_interval),
                 positive(),
                 "Wall-clock time between progress lines [s]"));
    }

    const std::string m = " m";

    // The cell: R_i < R_s < R_o, and no split in a Couette cell.
    void
    check_cell(const Scene &s, const CheckFailure &fail)
    {
      const auto &g = s.geometry;
      if (g.type == GeometryType::split_bottom)
        {
          if (!(g.inner_radius < g.split_radius))
            fail("geometry/inner radius",
                 exact_text(g.inner_radius) + m +
                   " is not allowed: the inner radius must be smaller than "
                   "geometry/split radius = " +
                   exact_text(g.split_radius) + m);
          if (!(g.split_radius < g.outer_radius))
            fail("geometry/split radius",
                 exact_text(g.split_radius) + m +
                   " is not allowed: the split radius must be smaller than "
                   "geometry/outer radius = " +
                   exact_text(g.outer_radius) + m);
        }
      else if (g.type == GeometryType::couette)
        {
          if (!(g.inner_radius < g.outer_radius))
            fail("geometry/inner radius",
                 exact_text(g.inner_radius) + m +
                   " is not allowed: the inner radius must be smaller than "
                   "geometry/outer radius = " +
                   exact_text(g.outer_radius) + m);
          if (g.bottom == BottomType::split)
            fail(
              "geometry/bottom",
              "'split' is not allowed for geometry/type = couette (no split): use rough or free");
        }
    }

    // The radii in order, and a layer thicker than one particle.
    void
    check_particles(const Scene &s, const CheckFailure &fail)
    {
      const auto &pa = s.particles;
      if (!(pa.radius_min <= pa.radius_max))
        fail("particles/radius min",
             exact_text(pa.radius_min) + m +
               " is not allowed: it must not exceed particles/radius max = " +
               exact_text(pa.radius_max) + m);
      if (!(pa.radius_min <= pa.mean_radius && pa.mean_radius <= pa.radius_max))
        fail("particles/mean radius",
             exact_text(pa.mean_radius) + m +
               " is not allowed: it must lie in [particles/radius min, "
               "particles/radius max] = [" +
               exact_text(pa.radius_min) + ", " + exact_text(pa.radius_max) +
               "] m");
      if (!(s.geometry.fill_height > 2 * pa.radius_max))
        fail("geometry/fill height",
             exact_text(s.geometry.fill_height) + m +
               " is not allowed: it must exceed 2 particles/radius max = " +
               approx_text(2 * pa.radius_max) + m);
    }

    // An underdamped contact (DESIGN.md §2), resolved by the time step.
    void
    check_time_step(const Scene &s, const CheckFailure &fail)
    {
      const auto  &pa  = s.particles;
      const auto  &c   = s.contact;
      const double t_c = shortest_contact_duration(c.normal_stiffness,
                                                   c.normal_damping,
                                                   pa.radius_min,
                                                   pa.density);
      if (!std::isfinite(t_c))
        {
          const double m_r = 0.5 * sphere_mass(pa.radius_min, pa.density);
          fail(
            "contact/normal damping",
            exact_text(c.normal_damping) +
              " kg/s is not allowed: it overdamps the contact of two "
              "particles of particles/radius min (no contact duration); it must be below "
              "2 sqrt(k m_r) = " +
              approx_text(2 * std::sqrt(c.normal_stiffness * m_r)) + " kg/s");
        }
      const double t_ref = scene_contact_duration(c.normal_stiffness,
                                                  c.normal_damping,
                                                  pa.mean_radius,
                                                  pa.density);
      if (s.dem.time_step > t_ref / 10)
        {
          char buf[400];
          std::snprintf(
            buf,
            sizeof buf,
            "%s s is not allowed: it exceeds t_c/10 = %.3g s (t_c = %.3g s, the contact "
            "duration of two particles of particles/mean radius); allowed: 0 < time step "
            "<= %.3g s, or 0 for t_c/50 = %.3g s",
            exact_text(s.dem.time_step).c_str(),
            t_ref / 10,
            t_ref,
            t_ref / 10,
            t_ref / 50);
          fail("dem/time step", buf);
        }
    }

    // Rotational periodicity with one image on each side: a particle near the
    // inner wall must not reach across the whole sector (it would need two
    // images of one neighbour, or meet its own).
    void
    check_sector(const Scene &s, const CheckFailure &fail)
    {
      const auto &g = s.geometry;
      if (g.type == GeometryType::box || !(g.sector_angle < 360))
        return;
      const double cutoff = 2 * s.particles.radius_max + scene_skin(s);
      const double phi    = std::min(g.sector_angle, 90.0) * M_PI / 180;
      const double across = g.inner_radius * std::sin(phi);
      if (across >= cutoff)
        return;
      char buf[500];
      std::snprintf(
        buf,
        sizeof buf,
        "%s degrees is not allowed: at geometry/inner radius = %s m the sector is %.3g mm across, "
        "less than the neighbour cut-off 2 particles/radius max + dem/skin = %.3g mm (a particle "
        "would meet two images of one neighbour); allowed: at least %.3g degrees for these radii, "
        "or a larger inner radius",
        exact_text(g.sector_angle).c_str(),
        exact_text(g.inner_radius).c_str(),
        1e3 * across,
        1e3 * cutoff,
        cutoff < g.inner_radius ?
          std::asin(cutoff / g.inner_radius) * 180 / M_PI :
          90.0);
      fail("geometry/sector angle", buf);
    }

    void
    check_initial_file(const Scene &s, const CheckFailure &fail)
    {
      const std::string &f = s.particles.initial_file;
      if (f.empty())
        return;
      namespace fs = std::filesystem;
      std::error_code ec;
      const char     *problem = nullptr;
      if (!fs::exists(f, ec))
        problem = "does not exist";
      else if (fs::is_directory(f, ec))
        problem = "is a directory";
      else if (!std::ifstream(f))
        problem = "cannot be read";
      if (problem)
        fail(
          "particles/initial file",
          quoted_value(f) + " " + problem +
            " (relative paths are taken from the working "
            "directory); allowed: a readable LAMMPS text dump, or empty to generate the "
            "particles");
    }

  } // namespace

  void
  declare_parameters(ParameterTable &t)
  {
    declare_entries(t);
    t.add_check(check_cell);
    t.add_check(check_particles);
    t.add_check(check_time_step);
    t.add_check(check_sector);
    t.add_check(check_initial_file);
  }

} // namespace shearband::dem
