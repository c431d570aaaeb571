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
#include "dem/geometry.h"
#include "interop/lammps_dump.h"

namespace shearband::interop {

namespace fs = std::filesystem;

namespace {

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

struct Sphere { double x, y, z, a, vx, vy, vz; };

// The packing: the scene's particles/initial file (the same one the embedded engine
// starts from), or N spheres of the scene's radius distribution on a square lattice
// above the bottom (they settle in the deck's first stage).
std::vector<Sphere> packing(const Scene& scene, bool& settled) {
  const auto& pp = scene.particles;
  std::vector<Sphere> out;
  if (!pp.initial_file.empty()) {
    settled = true;
    const auto snaps = read_dump_file(pp.initial_file, "particles/initial file");
    const auto p = particles_of(snaps.back(), pp.initial_file, "particles/initial file");
    for (std::size_t i = 0; i < p.size(); ++i)
      out.push_back({p.position[3 * i], p.position[3 * i + 1], p.position[3 * i + 2], p.radius[i], p.velocity[3 * i],
                     p.velocity[3 * i + 1], p.velocity[3 * i + 2]});
    return out;
  }
  settled = false;
  const auto& g = scene.geometry;
  const long long n = pp.number;
  if (n <= 0) throw InputError(scene.file, "particles/number", "export-lammps needs particles/number > 0 (or particles/initial file)");
  const dem::RadiusDistribution radii(pp.radius_min, pp.radius_max, pp.mean_radius);
  std::mt19937_64 rng(scene.dem.seed);
  const double s = 2.3 * pp.radius_max;
  const int nx = std::max(1, int(g.box_lx / s)), ny = std::max(1, int(g.box_ly / s));
  const double hx = g.box_lx / nx, hy = g.box_ly / ny;
  // Odd layers shifted by half a cell (each sphere above a hollow) and a small random
  // shift in x and y: the spheres settle into a disordered packing, not into columns.
  std::uniform_real_distribution<double> jitter(-0.05 * s, 0.05 * s);
  for (long long k = 0; k < n; ++k) {
    const long long layer = k / (nx * ny), in = k % (nx * ny);
    const double shift = layer % 2 ? 0.5 : 0.0;
    out.push_back({(in / ny + 0.5 + shift) * hx + jitter(rng), (in % ny + 0.5 + shift) * hy + jitter(rng),
                   s * (layer + 0.5) + 0.05 * s, radii(rng), 0, 0, 0});
  }
  return out;
}

void write_data_file(const std::string& path, const Scene& scene, const std::vector<Sphere>& p, double z_top) {
  std::ofstream f(path);
  f << "LAMMPS data file written by shearband export-lammps (scene " << scene.name << ")\n\n"
    << p.size() << " atoms\n1 atom types\n\n"
    << "0 " << num(scene.geometry.box_lx) << " xlo xhi\n0 " << num(scene.geometry.box_ly) << " ylo yhi\n0 "
    << num(z_top) << " zlo zhi\n\nAtoms # sphere\n\n";
  char line[256];
  // atom-ID atom-type diameter density x y z (ids from 1: LAMMPS ids are positive)
  for (std::size_t i = 0; i < p.size(); ++i) {
    std::snprintf(line, sizeof line, "%zu 1 %.17g %.17g %.17g %.17g %.17g\n", i + 1, 2 * p[i].a,
                  scene.particles.density, p[i].x, p[i].y, p[i].z);
    f << line;
  }
  f << "\nVelocities\n\n";
  for (std::size_t i = 0; i < p.size(); ++i) {
    std::snprintf(line, sizeof line, "%zu %.17g %.17g %.17g 0 0 0\n", i + 1, p[i].vx, p[i].vy, p[i].vz);
    f << line;
  }
  if (!f) throw RunError("export-lammps: cannot write " + path);
}

}  // namespace

double lammps_pair_damping(const Scene& scene) {
  const double m = sphere_mass(scene.particles.mean_radius, scene.particles.density);
  return scene.contact.normal_damping / (0.5 * m);
}
double lammps_wall_damping(const Scene& scene) {
  return scene.contact.normal_damping / sphere_mass(scene.particles.mean_radius, scene.particles.density);
}

namespace {

ExportResult export_box(const Scene& scene, const std::string& dir) {
  const auto& c = scene.contact;
  const auto& pp = scene.particles;
  ExportResult r;
  r.engine = "LAMMPS";
  bool settled = false;
  const auto spheres = packing(scene, settled);
  r.particles = (long long)spheres.size();
  for (const auto& s : spheres)
    if (s.z - s.a < -1e-12 * pp.mean_radius)
      throw InputError(pp.initial_file, "particles/initial file", "a particle reaches below the bottom wall z = 0");
  double z_max = 0;
  for (const auto& s : spheres) z_max = std::max(z_max, s.z + s.a);
  const double z_top = std::max(2 * scene.geometry.fill_height, z_max + 4 * pp.radius_max);
  const double tc = scene_contact_duration(c.normal_stiffness, c.normal_damping, pp.mean_radius, pp.density);
  const double dt = scene.dem.time_step > 0 ? scene.dem.time_step : tc / 50;
  const double skin = scene.dem.skin > 0 ? scene.dem.skin : 0.2 * pp.mean_radius;  // as dem/system.cc
  const long long every = std::max(1LL, std::llround(scene.averaging.sample_interval / dt));
  const long long start = std::llround(scene.averaging.start_time / dt);
  const long long steps = std::llround(scene.dem.end_time / dt);
  if (steps <= start) throw InputError(scene.file, "dem/end time", "must exceed averaging/start time for the dumps");
  const long long settle = std::llround(pp.settle_max_time / dt);
  r.time_step = dt;
  r.dump_every = every;
  r.steps = steps;

  write_data_file((fs::path(dir) / "particles.data").string(), scene, spheres, z_top);
  const double gn = lammps_pair_damping(scene), gw = lammps_wall_damping(scene);
  const double kt = c.tangential_stiffness > 0 ? c.tangential_stiffness : 2.0 / 7.0 * c.normal_stiffness;
  const double m_eff = 0.5 * sphere_mass(pp.mean_radius, pp.density);
  const bool friction = c.friction > 0;
  std::ostringstream d;
  d << "# LAMMPS input deck written by shearband export-lammps for the scene '" << scene.name << "' (" << scene.file
    << ").\n"
    << "# Run:  lmp -in in.shearband    or    mpirun -np 64 lmp -in in.shearband\n"
    << "# Then: shearband average particles.dump contacts.dump --scene SCENE.prm -o DIR\n"
    << "#\n"
    << "# Box " << num(scene.geometry.box_lx) << " m x " << num(scene.geometry.box_ly)
    << " m, periodic in x and y, flat wall at z = 0 (fix wall/gran), " << spheres.size() << " spheres"
    << (settled ? " from particles/initial file = " + pp.initial_file : std::string(" on a lattice, settled first")) << ".\n"
    << "# Contact: k_n = " << num(c.normal_stiffness) << " N/m; shearband's gamma_n = " << num(c.normal_damping)
    << " kg/s is LAMMPS' damping per unit\n"
    << "# effective mass: " << num(c.normal_damping) << " / m_eff = " << num(gn) << " 1/s between two spheres of the mean radius\n"
    << "# (m_eff = m/2 = " << num(m_eff) << " kg), " << num(gw) << " 1/s against the wall (m_eff = m). Exact for equal\n"
    << "# spheres; for a polydisperse packing LAMMPS' damping in kg/s varies with the pair's m_eff.\n"
    << "# Time step " << num(dt) << " s" << (scene.dem.time_step > 0 ? "" : " (t_c/50)") << ", dumps every " << every
    << " steps (averaging/sample interval) from t = " << num(scene.averaging.start_time) << " s to dem/end time = "
    << num(scene.dem.end_time) << " s.\n"
    << "# Wall contacts are not in compute pair/local: the imported stress lacks them (bins touching z = 0).\n\n"
    << "\n";
  // The set-up, written twice when the deck settles first: LAMMPS keeps the elapsed
  // time across reset_timestep, so the settled state is written, the run cleared and
  // the set-up repeated from the settled data file (the dumps' TIME starts at 0).
  auto setup = [&](const std::string& data) {
    d << "units           si\n"
      << "atom_style      sphere\n"
      << "boundary        p p fm\n"
      << "newton          off\n"
      << "comm_modify     vel yes\n"
      << "read_data       " << data << "\n";
    if (friction)
      d << "pair_style      gran/hooke/history " << num(c.normal_stiffness) << " " << num(kt) << " " << num(gn) << " "
        << num(c.tangential_damping / m_eff) << " " << num(c.friction) << " 1\n";
    else
      d << "pair_style      gran/hooke " << num(c.normal_stiffness) << " NULL " << num(gn) << " NULL 0.0 0\n";
    d << "pair_coeff      * *\n"
      << "neighbor        " << num(skin) << " bin\n"
      << "neigh_modify    delay 0 every 1 check yes\n"
      << "fix             integrate all nve/sphere\n"
      << "fix             gravity all gravity " << num(scene.dem.gravity) << " vector 0 0 -1\n"
      << "fix             bottom all wall/gran " << (friction ? "hooke/history " : "hooke ") << num(c.normal_stiffness)
      << (friction ? " " + num(kt) : std::string(" NULL")) << " " << num(gw) << " "
      << (friction ? num(c.tangential_damping / (2 * m_eff)) : std::string("NULL")) << " " << num(c.friction)
      << (friction ? " 1" : " 0") << " zplane 0.0 NULL\n"
      << "timestep        " << num(dt) << "\n"
      << "thermo          " << std::max(1LL, steps / 10) << "\n";
  };
  setup("particles.data");
  if (!settled) {
    d << "# settling (particles/settle max time); the settled packing is also the embedded\n"
      << "# engine's start: --set \"particles/initial file=settled.dump\"\n"
      << "run             " << settle << "\n"
      << "write_dump      all custom settled.dump id x y z radius vx vy vz\n"
      << "write_data      settled.data\n"
      << "clear\n";
    setup("settled.data");
  }
  if (start > 0) d << "run             " << start << "\n";
  d << "compute         sb_ids all property/local patom1 patom2 cutoff radius\n"
    << "compute         sb_pair all pair/local fx fy fz cutoff radius\n"
    << "dump            sb_particles all custom " << every << " particles.dump id x y z radius vx vy vz\n"
    << "dump_modify     sb_particles time yes\n"
    << "# columns: id1 id2 fx fy fz, the force on id1 (shearband reads this order)\n"
    << "dump            sb_contacts all local " << every
    << " contacts.dump c_sb_ids[1] c_sb_ids[2] c_sb_pair[1] c_sb_pair[2] c_sb_pair[3]\n"
    << "dump_modify     sb_contacts time yes\n"
    << "run             " << steps - start << "\n";
  std::ofstream((fs::path(dir) / "in.shearband")) << d.str();
  r.files = {"in.shearband", "particles.data"};
  r.run_command = "cd " + dir + " && lmp -in in.shearband";
  return r;
}

}  // namespace

ExportResult export_lammps(const Scene& scene, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw RunError("shearband export-lammps: cannot create '" + dir + "': " + ec.message());
  if (scene.geometry.type == GeometryType::box) return export_box(scene, dir);
  throw NotImplemented("shearband export-lammps: the LIGGGHTS deck for the ring cells is not written yet");
}

}  // namespace shearband::interop
