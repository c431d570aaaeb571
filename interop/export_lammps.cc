#include "interop/export_lammps.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "common/contact_law.h"
#include "common/errors.h"
#include "common/lammps_dump.h"
#include "dem/geometry.h"
#include "dem/preparation.h"
#include "dem/system.h"

namespace shearband::interop
{

  namespace fs = std::filesystem;
  using lammps::particles_of;
  using lammps::read_dump_file;

  namespace
  {

    std::string
    num(double v)
    {
      char b[40];
      std::snprintf(b, sizeof b, "%.10g", v);
      return b;
    }

    struct Sphere
    {
      double x, y, z, a, vx, vy, vz;
    };

    // The packing: the scene's particles/initial file (the same one the
    // embedded engine starts from), or N spheres of the scene's radius
    // distribution on a square lattice above the bottom (they settle in the
    // deck's first stage).
    std::vector<Sphere>
    packing(const Scene &scene, bool &settled)
    {
      const auto         &pp = scene.particles;
      std::vector<Sphere> out;
      if (!pp.initial_file.empty())
        {
          settled = true;
          const auto snaps =
            read_dump_file(pp.initial_file, "particles/initial file");
          const auto p = particles_of(snaps.back(),
                                      pp.initial_file,
                                      "particles/initial file");
          for (std::size_t i = 0; i < p.size(); ++i)
            out.push_back({p.position[3 * i],
                           p.position[3 * i + 1],
                           p.position[3 * i + 2],
                           p.radius[i],
                           p.velocity[3 * i],
                           p.velocity[3 * i + 1],
                           p.velocity[3 * i + 2]});
          return out;
        }
      settled           = false;
      const auto     &g = scene.geometry;
      const long long n = pp.number;
      if (n <= 0)
        throw InputError(
          scene.file,
          "particles/number",
          "export-lammps needs particles/number > 0 (or particles/initial file)");
      const dem::RadiusDistribution radii(pp.radius_min,
                                          pp.radius_max,
                                          pp.mean_radius);
      std::mt19937_64               rng(scene.dem.seed);
      const double                  s  = 2.3 * pp.radius_max;
      const int                     nx = std::max(1, int(g.box_lx / s)),
                ny                     = std::max(1, int(g.box_ly / s));
      const double hx = g.box_lx / nx, hy = g.box_ly / ny;
      // Odd layers shifted by half a cell (each sphere above a hollow) and a
      // small random shift in x and y: the spheres settle into a disordered
      // packing, not into columns.
      std::uniform_real_distribution<double> jitter(-0.05 * s, 0.05 * s);
      for (long long k = 0; k < n; ++k)
        {
          const long long layer = k / (nx * ny), in = k % (nx * ny);
          const double    shift = layer % 2 ? 0.5 : 0.0;
          out.push_back({(in / ny + 0.5 + shift) * hx + jitter(rng),
                         (in % ny + 0.5 + shift) * hy + jitter(rng),
                         s * (layer + 0.5) + 0.05 * s,
                         radii(rng),
                         0,
                         0,
                         0});
        }
      return out;
    }

    void
    write_data_file(const std::string         &path,
                    const Scene               &scene,
                    const std::vector<Sphere> &p,
                    double                     z_top)
    {
      std::ofstream f(path);
      f << "LAMMPS data file written by shearband export-lammps (scene "
        << scene.name << ")\n\n"
        << p.size() << " atoms\n1 atom types\n\n"
        << "0 " << num(scene.geometry.box_lx) << " xlo xhi\n0 "
        << num(scene.geometry.box_ly) << " ylo yhi\n0 " << num(z_top)
        << " zlo zhi\n\nAtoms # sphere\n\n";
      char line[256];
      // atom-ID atom-type diameter density x y z (ids from 1: LAMMPS ids are
      // positive)
      for (std::size_t i = 0; i < p.size(); ++i)
        {
          std::snprintf(line,
                        sizeof line,
                        "%zu 1 %.17g %.17g %.17g %.17g %.17g\n",
                        i + 1,
                        2 * p[i].a,
                        scene.particles.density,
                        p[i].x,
                        p[i].y,
                        p[i].z);
          f << line;
        }
      f << "\nVelocities\n\n";
      for (std::size_t i = 0; i < p.size(); ++i)
        {
          std::snprintf(line,
                        sizeof line,
                        "%zu %.17g %.17g %.17g 0 0 0\n",
                        i + 1,
                        p[i].vx,
                        p[i].vy,
                        p[i].vz);
          f << line;
        }
      if (!f)
        throw RunError("export-lammps: cannot write " + path);
    }

  } // namespace

  double
  lammps_pair_damping(const Scene &scene)
  {
    const double m =
      sphere_mass(scene.particles.mean_radius, scene.particles.density);
    return scene.contact.normal_damping / (0.5 * m);
  }
  double
  lammps_wall_damping(const Scene &scene)
  {
    return scene.contact.normal_damping /
           sphere_mass(scene.particles.mean_radius, scene.particles.density);
  }

  namespace
  {

    // The deck's time step, skin and step counts (the embedded engine's
    // defaults), shared by the box and the ring decks; fills the result's
    // time_step, dump_every and steps.
    struct DeckSchedule
    {
      double    dt, skin;
      long long every, start, steps, settle;
    };
    DeckSchedule
    schedule(const Scene &scene, ExportResult &r)
    {
      DeckSchedule d;
      d.dt   = scene_time_step(scene);
      d.skin = scene_skin(scene);
      d.every =
        std::max(1LL, std::llround(scene.averaging.sample_interval / d.dt));
      d.start = std::llround(scene.averaging.start_time / d.dt);
      d.steps = std::llround(scene.dem.end_time / d.dt);
      if (d.steps <= d.start)
        throw InputError(scene.file,
                         "dem/end time",
                         "must exceed averaging/start time for the dumps");
      d.settle     = std::llround(scene.particles.settle_max_time / d.dt);
      r.time_step  = d.dt;
      r.dump_every = d.every;
      r.steps      = d.steps;
      return d;
    }

    ExportResult
    export_box(const Scene &scene, const std::string &dir)
    {
      const auto  &c  = scene.contact;
      const auto  &pp = scene.particles;
      ExportResult r;
      r.engine           = "LAMMPS";
      bool       settled = false;
      const auto spheres = packing(scene, settled);
      r.particles        = (long long)spheres.size();
      for (const auto &s : spheres)
        if (s.z - s.a < -1e-12 * pp.mean_radius)
          throw InputError(pp.initial_file,
                           "particles/initial file",
                           "a particle reaches below the bottom wall z = 0");
      double z_max = 0;
      for (const auto &s : spheres)
        z_max = std::max(z_max, s.z + s.a);
      const double z_top =
        std::max(2 * scene.geometry.fill_height, z_max + 4 * pp.radius_max);
      const DeckSchedule sched = schedule(scene, r);
      const double       dt = sched.dt, skin = sched.skin;
      const long long    every = sched.every, start = sched.start,
                      steps = sched.steps, settle = sched.settle;

      write_data_file((fs::path(dir) / "particles.data").string(),
                      scene,
                      spheres,
                      z_top);
      const double gn          = lammps_pair_damping(scene),
                   gw          = lammps_wall_damping(scene);
      const double       kt    = c.tangential_stiffness > 0 ?
                                   c.tangential_stiffness :
                                   2.0 / 7.0 * c.normal_stiffness;
      const double       m_eff = 0.5 * sphere_mass(pp.mean_radius, pp.density);
      const bool         friction = c.friction > 0;
      std::ostringstream d;
      d << "# LAMMPS input deck written by shearband export-lammps for the scene '"
        << scene.name << "' (" << scene.file << ").\n"
        << "# Run:  lmp -in in.shearband    or    mpirun -np 64 lmp -in in.shearband\n"
        << "# Then: shearband average particles.dump contacts.dump --scene SCENE.prm -o DIR\n"
        << "#\n"
        << "# Box " << num(scene.geometry.box_lx) << " m x "
        << num(scene.geometry.box_ly)
        << " m, periodic in x and y, flat wall at z = 0 (fix wall/gran), "
        << spheres.size() << " spheres"
        << (settled ? " from particles/initial file = " + pp.initial_file :
                      std::string(" on a lattice, settled first"))
        << ".\n"
        << "# Contact: k_n = " << num(c.normal_stiffness)
        << " N/m; shearband's gamma_n = " << num(c.normal_damping)
        << " kg/s is LAMMPS' damping per unit\n"
        << "# effective mass: " << num(c.normal_damping)
        << " / m_eff = " << num(gn)
        << " 1/s between two spheres of the mean radius\n"
        << "# (m_eff = m/2 = " << num(m_eff) << " kg), " << num(gw)
        << " 1/s against the wall (m_eff = m). Exact for equal\n"
        << "# spheres; for a polydisperse packing LAMMPS' damping in kg/s varies with the pair's m_eff.\n"
        << "# Time step " << num(dt) << " s"
        << (scene.dem.time_step > 0 ? "" : " (t_c/50)") << ", dumps every "
        << every << " steps (averaging/sample interval) from t = "
        << num(scene.averaging.start_time)
        << " s to dem/end time = " << num(scene.dem.end_time) << " s.\n"
        << "# Wall contacts are not in compute pair/local: the imported stress lacks them (bins touching z = 0).\n\n"
        << "\n";
      // The set-up, written twice when the deck settles first: LAMMPS keeps the
      // elapsed time across reset_timestep, so the settled state is written,
      // the run cleared and the set-up repeated from the settled data file (the
      // dumps' TIME starts at 0).
      auto setup = [&](const std::string &data) {
        d << "units           si\n"
          << "atom_style      sphere\n"
          << "boundary        p p fm\n"
          << "newton          off\n"
          << "comm_modify     vel yes\n"
          << "read_data       " << data << "\n";
        if (friction)
          d << "pair_style      gran/hooke/history " << num(c.normal_stiffness)
            << " " << num(kt) << " " << num(gn) << " "
            << num(c.tangential_damping / m_eff) << " " << num(c.friction)
            << " 1\n";
        else
          d << "pair_style      gran/hooke " << num(c.normal_stiffness)
            << " NULL " << num(gn) << " NULL 0.0 0\n";
        d << "pair_coeff      * *\n"
          << "neighbor        " << num(skin) << " bin\n"
          << "neigh_modify    delay 0 every 1 check yes\n"
          << "fix             integrate all nve/sphere\n"
          << "fix             gravity all gravity " << num(scene.dem.gravity)
          << " vector 0 0 -1\n"
          << "fix             bottom all wall/gran "
          << (friction ? "hooke/history " : "hooke ") << num(c.normal_stiffness)
          << (friction ? " " + num(kt) : std::string(" NULL")) << " " << num(gw)
          << " "
          << (friction ? num(c.tangential_damping / (2 * m_eff)) :
                         std::string("NULL"))
          << " " << num(c.friction) << (friction ? " 1" : " 0")
          << " zplane 0.0 NULL\n"
          << "timestep        " << num(dt) << "\n"
          << "thermo          " << std::max(1LL, steps / 10) << "\n";
      };
      setup("particles.data");
      if (!settled)
        {
          d << "# settling (particles/settle max time); the settled packing is also the embedded\n"
            << "# engine's start: --set \"particles/initial file=settled.dump\"\n"
            << "run             " << settle << "\n"
            << "write_dump      all custom settled.dump id x y z radius vx vy vz\n"
            << "write_data      settled.data\n"
            << "clear\n";
          setup("settled.data");
        }
      if (start > 0)
        d << "run             " << start << "\n";
      d << "compute         sb_ids all property/local patom1 patom2 cutoff radius\n"
        << "compute         sb_pair all pair/local fx fy fz cutoff radius\n"
        << "dump            sb_particles all custom " << every
        << " particles.dump id x y z radius vx vy vz\n"
        << "dump_modify     sb_particles time yes\n"
        << "# columns: id1 id2 fx fy fz, the force on id1 (shearband reads this order)\n"
        << "dump            sb_contacts all local " << every
        << " contacts.dump c_sb_ids[1] c_sb_ids[2] c_sb_pair[1] c_sb_pair[2] c_sb_pair[3]\n"
        << "dump_modify     sb_contacts time yes\n"
        << "run             " << steps - start << "\n";
      std::ofstream((fs::path(dir) / "in.shearband")) << d.str();
      r.files       = {"in.shearband", "particles.data"};
      r.run_command = "cd " + dir + " && lmp -in in.shearband";
      return r;
    }

  } // namespace

  namespace
  {

    // ------------------------------------------------------------ LIGGGHTS
    // (rings)

    // Triangulated surfaces in ASCII STL (LIGGGHTS fix mesh/surface reads
    // them).
    struct Stl
    {
      std::ostringstream out;
      explicit Stl(const std::string &name)
      {
        out << "solid " << name << "\n";
      }
      void
      triangle(const double *a, const double *b, const double *c)
      {
        // The normal of (a, b, c); LIGGGHTS' walls are two-sided, the
        // orientation is informative only.
        const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
                     v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double       n[3] = {u[1] * v[2] - u[2] * v[1],
                             u[2] * v[0] - u[0] * v[2],
                             u[0] * v[1] - u[1] * v[0]};
        const double len  = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (double &x : n)
          x /= len;
        out << " facet normal " << num(n[0]) << " " << num(n[1]) << " "
            << num(n[2]) << "\n  outer loop\n";
        for (const double *p : {a, b, c})
          out << "   vertex " << num(p[0]) << " " << num(p[1]) << " "
              << num(p[2]) << "\n";
        out << "  endloop\n endfacet\n";
      }
      void
      save(const std::string &path, const std::string &name)
      {
        out << "endsolid " << name << "\n";
        std::ofstream f(path);
        f << out.str();
        if (!f)
          throw RunError("export-lammps: cannot write " + path);
      }
    };

    // Facets about one mean diameter wide and high: LIGGGHTS refuses a
    // mesh/surface with very thin triangles and imports large meshes slowly.
    // The chord error of a facet of width d on radius R is about d^2 / (8 R), a
    // small fraction of d on the radii of a ring cell.
    struct Facets
    {
      int    segments; // around the axis
      double size;     // the target edge length [m]
    };

    Facets
    facets_for(double radius, double diameter)
    {
      return {std::max(72, int(std::ceil(2 * pi * radius / diameter))),
              diameter};
    }

    int
    subdivisions(double length, double size)
    {
      return std::max(1, int(std::ceil(length / size)));
    }

    void
    write_cylinder(const std::string &path,
                   double             radius,
                   double             height,
                   double             diameter)
    {
      Stl          stl("cylinder");
      const Facets f         = facets_for(radius, diameter);
      const int stl_segments = f.segments, rows = subdivisions(height, f.size);
      for (int j = 0; j < rows; ++j)
        {
          const double z0 = height * j / rows, z1 = height * (j + 1) / rows;
          for (int k = 0; k < stl_segments; ++k)
            {
              const double a0    = 2 * pi * k / stl_segments,
                           a1    = 2 * pi * (k + 1) / stl_segments;
              const double p0[3] = {radius * std::cos(a0),
                                    radius * std::sin(a0),
                                    z0};
              const double p1[3] = {radius * std::cos(a1),
                                    radius * std::sin(a1),
                                    z0};
              const double q0[3] = {p0[0], p0[1], z1},
                           q1[3] = {p1[0], p1[1], z1};
              stl.triangle(p0, p1, q1);
              stl.triangle(p0, q1, q0);
            }
        }
      stl.save(path, "cylinder");
    }

    void
    write_annulus(const std::string &path,
                  double             r_in,
                  double             r_out,
                  double             diameter)
    {
      Stl          stl("annulus");
      const Facets f            = facets_for(r_out, diameter);
      const int    stl_segments = f.segments,
                rings           = subdivisions(r_out - r_in, f.size);
      for (int j = 0; j < rings; ++j)
        {
          const double r0 = r_in + (r_out - r_in) * j / rings,
                       r1 = r_in + (r_out - r_in) * (j + 1) / rings;
          for (int k = 0; k < stl_segments; ++k)
            {
              const double a0    = 2 * pi * k / stl_segments,
                           a1    = 2 * pi * (k + 1) / stl_segments;
              const double p0[3] = {r0 * std::cos(a0), r0 * std::sin(a0), 0},
                           p1[3] = {r0 * std::cos(a1), r0 * std::sin(a1), 0};
              const double q0[3] = {r1 * std::cos(a0), r1 * std::sin(a0), 0},
                           q1[3] = {r1 * std::cos(a1), r1 * std::sin(a1), 0};
              stl.triangle(p0, q0, q1);
              stl.triangle(p0, q1, p1);
            }
        }
      stl.save(path, "annulus");
    }

    // A symmetric per-type-pair matrix for LIGGGHTS' fix property/global ...
    // peratomtypepair 4: types 1 mobile, 2 glued at rest, 3 glued rotating, 4
    // the mesh walls.
    std::string
    type_matrix(double particles, double walls)
    {
      std::string m;
      for (int i = 1; i <= 4; ++i)
        for (int j = 1; j <= 4; ++j)
          m += " " + num(i == 4 || j == 4 ? walls : particles);
      return m;
    }

    ExportResult
    export_ring(const Scene &scene, const std::string &dir)
    {
      const auto  &g  = scene.geometry;
      const auto  &c  = scene.contact;
      const auto  &pp = scene.particles;
      ExportResult r;
      r.engine = "LIGGGHTS";
      // LIGGGHTS has no rotational periodicity: the embedded engine's initial
      // state of the sector (the same glued wall particles and the same
      // insertion lattice), turned by k Phi, k = 0 .. 360/Phi - 1, fills the
      // full ring.
      const double copies_real = 360.0 / g.sector_angle;
      const int    copies      = int(std::lround(copies_real));
      if (std::abs(copies_real - copies) > 1e-9)
        throw InputError(
          scene.file,
          "geometry/sector angle",
          "LIGGGHTS has no rotational periodicity, so the full ring is exported: 360 / sector angle must be "
          "a whole number, it is " +
            num(copies_real));
      dem::System     sys(scene, dem::Geometry::from_scene(scene));
      std::mt19937_64 rng(scene.dem.seed);
      dem::populate(sys, scene, rng);
      const auto &p = sys.particles;
      struct Atom
      {
        int    type;
        double d, x, y, z, vx, vy, vz;
      };
      std::vector<Atom> atoms;
      const double      phi = g.sector_angle * pi / 180;
      for (int k = 0; k < copies; ++k)
        {
          const double cs = std::cos(k * phi), sn = std::sin(k * phi);
          for (std::size_t i = 0; i < p.n_real; ++i)
            {
              const int type = p.motion[i] == dem::Motion::mobile      ? 1 :
                               p.motion[i] == dem::Motion::wall_static ? 2 :
                                                                         3;
              atoms.push_back({type,
                               2 * p.radius[i],
                               cs * p.x[i] - sn * p.y[i],
                               sn * p.x[i] + cs * p.y[i],
                               p.z[i],
                               cs * p.vx[i] - sn * p.vy[i],
                               sn * p.vx[i] + cs * p.vy[i],
                               p.vz[i]});
            }
        }
      r.particles        = (long long)atoms.size();
      const bool settled = !pp.initial_file.empty();
      double     z_max   = 0;
      for (const auto &a : atoms)
        z_max = std::max(z_max, a.z + 0.5 * a.d);
      const double h_wall =
        std::max(1.25 * g.fill_height, z_max + 2 * pp.radius_max);
      const DeckSchedule sched = schedule(scene, r);
      const double       dt = sched.dt, skin = sched.skin;
      const long long    every = sched.every, start = sched.start,
                      steps = sched.steps, settle = sched.settle;

      const fs::path out(dir);
      const double   facet = 2 * pp.mean_radius;
      write_cylinder((out / "inner_cylinder.stl").string(),
                     g.inner_radius,
                     h_wall,
                     facet);
      write_cylinder((out / "outer_cylinder.stl").string(),
                     g.outer_radius,
                     h_wall,
                     facet);
      const bool split =
        g.type == GeometryType::split_bottom && g.bottom == BottomType::split;
      if (split)
        {
          write_annulus((out / "inner_disk.stl").string(),
                        g.inner_radius,
                        g.split_radius,
                        facet);
          write_annulus((out / "outer_ring.stl").string(),
                        g.split_radius,
                        g.outer_radius,
                        facet);
        }
      else
        {
          write_annulus((out / "bottom.stl").string(),
                        g.inner_radius,
                        g.outer_radius,
                        facet);
        }
      {
        std::ofstream f(out / "particles.data");
        f << "LIGGGHTS data file written by shearband export-lammps (scene "
          << scene.name << ")\n\n"
          << atoms.size() << " atoms\n4 atom types\n\n"
          << num(-1.01 * g.outer_radius) << " " << num(1.01 * g.outer_radius)
          << " xlo xhi\n"
          << num(-1.01 * g.outer_radius) << " " << num(1.01 * g.outer_radius)
          << " ylo yhi\n"
          << num(-2 * pp.radius_max) << " " << num(h_wall + 2 * pp.radius_max)
          << " zlo zhi\n\nAtoms\n\n";
        char line[256];
        for (std::size_t i = 0; i < atoms.size(); ++i)
          {
            std::snprintf(line,
                          sizeof line,
                          "%zu %d %.17g %.17g %.17g %.17g %.17g\n",
                          i + 1,
                          atoms[i].type,
                          atoms[i].d,
                          pp.density,
                          atoms[i].x,
                          atoms[i].y,
                          atoms[i].z);
            f << line;
          }
        f << "\nVelocities\n\n";
        for (std::size_t i = 0; i < atoms.size(); ++i)
          {
            std::snprintf(line,
                          sizeof line,
                          "%zu %.17g %.17g %.17g 0 0 0\n",
                          i + 1,
                          atoms[i].vx,
                          atoms[i].vy,
                          atoms[i].vz);
            f << line;
          }
      }
      const double kt = c.tangential_stiffness > 0 ?
                          c.tangential_stiffness :
                          2.0 / 7.0 * c.normal_stiffness;
      const double period =
        scene.drive.rotation_rate > 0 ? 1.0 / scene.drive.rotation_rate : 0;
      std::ostringstream d;
      d << "# LIGGGHTS input deck written by shearband export-lammps for the scene '"
        << scene.name << "' (" << scene.file << ").\n"
        << "# Written for LIGGGHTS-PUBLIC 3.8.0 (Debian's liggghts), which shearband's tests run it with:\n"
        << "# the hooke/stiffness model with absolute_damping (gamma in kg/s); compute pair/gran/local id force\n"
        << "# gives id1 id2 periodic-flag fx fy fz.\n"
        << "#\n"
        << "# Geometry: " << (split ? "split-bottom" : "Couette")
        << " ring cell, R_i = " << num(g.inner_radius)
        << " m, R_o = " << num(g.outer_radius) << " m"
        << (split ? ", R_s = " + num(g.split_radius) + " m" : std::string())
        << ", mesh walls (STL, frictionless like shearband's smooth walls):\n"
        << "#   inner_cylinder.stl at rest, outer_cylinder.stl rotating"
        << (split ?
              ", inner_disk.stl (r < R_s) at rest, outer_ring.stl (r > R_s) rotating" :
              ", bottom.stl at rest")
        << ",\n"
        << "#   Omega = 2 pi f_o, period " << num(period)
        << " s (fix move/mesh ... rotate). The roughness and the drive come\n"
        << "#   from glued particles as in shearband: type 2 at rest, type 3 turning (fix move rotate); type 1 is mobile.\n"
        << "# Sector: LIGGGHTS has no rotational periodicity, so the FULL RING is exported: the scene's sector of "
        << num(g.sector_angle) << " degrees\n"
        << "#   turned " << copies << " times (" << atoms.size()
        << " particles). Average with the full ring:\n"
        << "#   shearband average particles.dump contacts.dump --scene SCENE.prm --set \"geometry/sector angle=360\"\n"
        << "#   (glued particles are marked by the dump column v_glued; wall-mesh contacts are not in pair/gran/local.)\n"
        << "# The dumps have no ITEM: TIME: shearband takes TIMESTEP x dem/time step ("
        << num(dt) << " s), counted from\n"
        << "#   the start of shearing (reset_timestep 0 after settling).\n\n"
        << "atom_style      sphere\n"
        << "atom_modify     map array\n"
        << "boundary        f f f\n"
        << "newton          off\n"
        << "communicate     single vel yes\n"
        << "units           si\n"
        << "read_data       particles.data\n"
        << "neighbor        " << num(skin) << " bin\n"
        << "neigh_modify    delay 0\n"
        << "fix             m1 all property/global kn peratomtypepair 4"
        << type_matrix(c.normal_stiffness, c.normal_stiffness) << "\n"
        << "fix             m2 all property/global kt peratomtypepair 4"
        << type_matrix(kt, kt) << "\n"
        << "fix             m3 all property/global gamman_abs peratomtypepair 4"
        << type_matrix(c.normal_damping, c.normal_damping) << "\n"
        << "fix             m4 all property/global gammat_abs peratomtypepair 4"
        << type_matrix(c.tangential_damping, c.tangential_damping) << "\n"
        << "fix             m5 all property/global coefficientFriction peratomtypepair 4"
        << type_matrix(c.friction, 0.0) << "\n"
        << "pair_style      gran model hooke/stiffness tangential history absolute_damping on\n"
        << "pair_coeff      * *\n"
        << "timestep        " << num(dt) << "\n"
        << "fix             gravity all gravity " << num(scene.dem.gravity)
        << " vector 0.0 0.0 -1.0\n"
        << "fix             inner all mesh/surface file inner_cylinder.stl type 4\n"
        << "fix             outer all mesh/surface file outer_cylinder.stl type 4\n";
      if (split)
        d << "fix             disk all mesh/surface file inner_disk.stl type 4\n"
          << "fix             ring all mesh/surface file outer_ring.stl type 4\n"
          << "fix             walls all wall/gran model hooke/stiffness tangential history mesh n_meshes 4 meshes inner outer disk ring absolute_damping on\n";
      else
        d << "fix             bottom all mesh/surface file bottom.stl type 4\n"
          << "fix             walls all wall/gran model hooke/stiffness tangential history mesh n_meshes 3 meshes inner outer bottom absolute_damping on\n";
      d << "group           mobile type 1\n"
        << "group           glued_turning type 3\n"
        << "fix             integrate mobile nve/sphere\n"
        << "# LIGGGHTS requires pair/gran/local to exist before the first run.\n"
        << "compute         sb_pair all pair/gran/local id force\n"
        << "variable        glued atom type>1\n"
        << "thermo          " << std::max(1LL, steps / 10) << "\n";
      if (!settled)
        d << "# settling with the walls at rest (particles/settle max time); the settled packing is also the\n"
          << "# embedded engine's start: --set \"particles/initial file=settled.dump\" \n"
          << "# (a scene of geometry/sector angle = 360 with the same seed, which glues the same wall particles)\n"
          << "run             " << settle << "\n"
          << "write_dump      mobile custom settled.dump id x y z radius vx vy vz\n";
      d << "reset_timestep  0\n"
        << "fix             turn_outer all move/mesh mesh outer rotate origin 0. 0. 0. axis 0. 0. 1. period "
        << num(period) << "\n";
      if (split)
        d << "fix             turn_ring all move/mesh mesh ring rotate origin 0. 0. 0. axis 0. 0. 1. period "
          << num(period) << "\n";
      d << "fix             turn_glued glued_turning move rotate 0 0 0 0 0 1 "
        << num(period) << "\n";
      if (start > 0)
        d << "run             " << start << "\n";
      d << "dump            sb_particles all custom " << every
        << " particles.dump id x y z radius vx vy vz v_glued\n"
        << "# columns: id1 id2 fx fy fz, the force on id1 (shearband reads this order)\n"
        << "dump            sb_contacts all local " << every
        << " contacts.dump c_sb_pair[1] c_sb_pair[2] c_sb_pair[4] c_sb_pair[5] c_sb_pair[6]\n"
        << "run             " << steps - start << "\n";
      std::ofstream(out / "in.liggghts") << d.str();
      r.files = {"in.liggghts",
                 "particles.data",
                 "inner_cylinder.stl",
                 "outer_cylinder.stl"};
      if (split)
        {
          r.files.push_back("inner_disk.stl");
          r.files.push_back("outer_ring.stl");
        }
      else
        r.files.push_back("bottom.stl");
      r.run_command =
        "cd " + dir +
        " && liggghts -in in.liggghts  (or mpirun -np N liggghts -in in.liggghts)";
      return r;
    }

  } // namespace

  ExportResult
  export_lammps(const Scene &scene, const std::string &dir)
  {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec)
      throw RunError("shearband export-lammps: cannot create '" + dir +
                     "': " + ec.message());
    if (scene.geometry.type == GeometryType::box)
      return export_box(scene, dir);
    return export_ring(scene, dir);
  }

} // namespace shearband::interop
