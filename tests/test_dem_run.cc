// Whole-engine behaviour: the rotating ring drives, resume is exact, runs are
// reproducible and (up to round-off) independent of the thread count.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <random>
#include <sstream>

#include "averaging/online.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"
#include "dem/preparation.h"
#include "dem/run.h"
#include "dem_fixtures.h"

using namespace shearband;

namespace
{

  // A 30 degree sector of the seed's cell with a few hundred frictional
  // particles.
  Scene
  small_cell(long long number, double fill_height)
  {
    Scene s;
    s.name                             = "small";
    s.geometry.type                    = GeometryType::split_bottom;
    s.geometry.sector_angle            = 30;
    s.geometry.fill_height             = fill_height;
    s.particles.number                 = number;
    s.particles.settle_energy_fraction = 1e-2;
    s.contact.friction                 = 0.5;
    s.drive.rotation_rate              = 0.1;
    s.dem.progress_interval            = 1e9;
    return s;
  }


} // namespace

TEST_CASE(
  "wall roughness: the glued bumps cover the walls as asked, none overlapping another or its periodic images",
  "[dem][walls]")
{
  Scene scene                  = small_cell(50, 0.01);
  scene.geometry.wall_coverage = 0.4;
  scene.geometry.sector_angle  = 40;
  const dem::Geometry geo      = dem::Geometry::from_scene(scene);
  dem::System         sys(scene, geo);
  std::mt19937_64     rng(5);
  dem::populate(sys, scene, rng);
  const auto &p = sys.particles;
  REQUIRE(p.n_real > p.n_mobile + 100);
  // The bumps on the bottom, z = 0: their area fraction is the coverage asked
  // for, up to the last bump placed.
  const double a_max = scene.particles.radius_max;
  const double area =
    0.5 * geo.sector * (geo.r_out * geo.r_out - geo.r_in * geo.r_in);
  double on_bottom = 0;
  for (std::size_t k = p.n_mobile; k < p.n_real; ++k)
    if (p.z[k] == 0)
      on_bottom += 3.14159265358979 * p.radius[k] * p.radius[k];
  CHECK(on_bottom / area >= 0.4);
  CHECK(on_bottom / area < 0.4 + 3.14159265358979 * a_max * a_max / area);
  // Every pair of bumps, each against the other and its images at +-Phi.
  std::size_t overlapping = 0;
  for (std::size_t i = p.n_mobile; i < p.n_real; ++i)
    for (std::size_t j = i + 1; j < p.n_real; ++j)
      for (const double ang : {0.0, geo.sector, -geo.sector})
        {
          const double xj = std::cos(ang) * p.x[j] - std::sin(ang) * p.y[j],
                       yj = std::sin(ang) * p.x[j] + std::cos(ang) * p.y[j];
          const double dx = p.x[i] - xj, dy = p.y[i] - yj, dz = p.z[i] - p.z[j],
                       s = p.radius[i] + p.radius[j];
          overlapping += dx * dx + dy * dy + dz * dz < s * s * (1 - 1e-12);
        }
  CHECK(overlapping == 0);
}

TEST_CASE(
  "particles on the rotating ring are carried at Omega r, on the inner disk they stay",
  "[dem][walls]")
{
  Scene scene = small_cell(600, 0.004); // about one layer on the bottom
  // Glued particles hit resting ones at Omega r: 2 cm/s keeps that impact at
  // ~1.5 % overlap with the seed's soft k = 100 N/m.
  scene.drive.rotation_rate = 0.03;
  dem::System     sys(scene, dem::Geometry::from_scene(scene));
  std::mt19937_64 rng(3);
  dem::populate(sys, scene, rng);
  sys.initialise();
  sys.speed_limit = dem::settling_speed_limit(scene);
  test::run_for(sys, 0.3);
  sys.speed_limit = 0;
  sys.start_shearing();
  test::run_for(sys, 0.25);
  const auto &p    = sys.particles;
  double      ring = 0, disk = 0;
  int         n_ring = 0, n_disk = 0;
  for (std::size_t i = 0; i < p.n_mobile; ++i)
    {
      if (p.z[i] > 2 * scene.particles.radius_max)
        continue; // bottom layer only
      const double r     = std::hypot(p.x[i], p.y[i]);
      const double omega = (p.x[i] * p.vy[i] - p.y[i] * p.vx[i]) / (r * r);
      if (r > scene.geometry.split_radius + 0.004 &&
          r < scene.geometry.outer_radius - 0.004)
        {
          ring += omega;
          ++n_ring;
        }
      if (r < scene.geometry.split_radius - 0.004 &&
          r > scene.geometry.inner_radius + 0.004)
        {
          disk += omega;
          ++n_disk;
        }
    }
  REQUIRE(n_ring > 20);
  REQUIRE(n_disk > 20);
  const double Omega = sys.geometry.omega;
  INFO("ring " << n_ring << " particles, disk " << n_disk);
  CHECK(ring / n_ring / Omega == Approx(1.0).margin(0.05));
  CHECK(disk / n_disk / Omega == Approx(0.0).margin(0.05));
}

namespace
{

  std::vector<double>
  state(const std::string &checkpoint)
  {
    Hdf5File            f(checkpoint, Hdf5File::Mode::read);
    std::vector<double> all;
    // Rotations and springs: frictional checkpoints only.
    for (const char *name : {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"})
      {
        if (name[0] == 'w' && !f.exists(std::string("/particles/") + name))
          continue;
        const auto v = f.read_double(std::string("/particles/") + name);
        all.insert(all.end(), v.begin(), v.end());
      }
    for (const char *name : {"/springs/x", "/springs/y", "/springs/z"})
      {
        if (!f.exists(name))
          continue;
        const auto v = f.read_double(name);
        all.insert(all.end(), v.begin(), v.end());
      }
    all.push_back(f.read_attribute_double("time"));
    return all;
  }

  Scene
  run_scene()
  {
    Scene s                     = small_cell(250, 0.01);
    s.dem.end_time              = 0.02;
    s.dem.checkpoint_interval   = 0.01;
    s.averaging.sample_interval = 0.004; // online fields: 5 samples in 3 blocks
    s.averaging.block_interval  = 0.008;
    s.averaging.window_interval = 0.01; // and time windows from the shear start
    s.text                      = "test scene";
    return s;
  }

  // Every field of two fields files, value by value (NaN equals NaN); returns
  // the count.
  std::size_t
  expect_same_fields(const FieldsData &a, const FieldsData &b)
  {
    std::size_t values = 0;
    REQUIRE(a.fields.size() == b.fields.size());
    for (const auto &[name, va] : a.fields)
      {
        REQUIRE(b.fields.count(name) == 1);
        const auto &vb = b.fields.at(name);
        REQUIRE(va.size() == vb.size());
        for (std::size_t k = 0; k < va.size(); ++k)
          {
            if (std::isnan(va[k]) && std::isnan(vb[k]))
              continue;
            INFO(name << "[" << k << "]");
            REQUIRE(va[k] == vb[k]);
            ++values;
          }
      }
    return values;
  }

} // namespace

TEST_CASE(
  "resume: N steps in one go equal N/2, checkpoint, resume, N/2, bitwise",
  "[dem][resume]")
{
  // Frictional on 1 thread; frictionless on 2 (fixed balance), where the row
  // split decides which row takes a pair and which forces are summed directly:
  // the restored state must give the split of the run that wrote it.
  const auto [threads, friction] =
    GENERATE(std::make_pair(1, 0.5), std::make_pair(2, 0.0));
  INFO(threads << " thread(s), friction " << friction);
  dem::RunOptions options;
  options.quiet            = true;
  Scene scene              = run_scene();
  scene.dem.threads        = threads;
  scene.contact.friction   = friction;
  const std::string once   = test::temp_dir("resume_once"),
                    twice  = test::temp_dir("resume_twice");
  options.output_directory = once;
  const auto summary       = averaging::run_with_averaging(scene, options);
  CHECK(summary.simulated_time == Approx(0.02).margin(1e-5));

  options.output_directory = twice;
  scene.dem.end_time       = 0.01;
  averaging::run_with_averaging(scene, options);
  const auto half    = state(twice + "/checkpoint.h5");
  scene.dem.end_time = 0.02;
  options.resume     = true;
  averaging::run_with_averaging(scene, options);

  const auto a = state(once + "/checkpoint.h5"),
             b = state(twice + "/checkpoint.h5");
  REQUIRE(a.size() == b.size());
  CHECK(a.back() == Approx(0.02).margin(1e-5));
  CHECK(a != half); // the second half did move the particles
  CHECK(a == b);    // bitwise
  // The online fields: the samples before the checkpoint travelled in it.
  const FieldsData fa = read_fields(once + "/fields.h5"),
                   fb = read_fields(twice + "/fields.h5");
  CHECK(fa.numbers.at("samples") == 5);
  CHECK(fb.numbers.at("samples") == 5);
  CHECK(fa.numbers.at("blocks") == 3);
  CHECK(expect_same_fields(fa, fb) > 1000);
  // Windows [0, 0.01), [0.01, 0.02), [0.02, ...): samples at 0.004 0.008 |
  // 0.012 0.016 | 0.020.
  REQUIRE(fa.window_time.size() == 3);
  CHECK(fa.window_time[0] == Approx(0.006).margin(1e-4));
  CHECK(fa.window_time[1] == Approx(0.014).margin(1e-4));
  CHECK(fa.window_time[2] == Approx(0.020).margin(1e-4));
  CHECK(fa.window_time == fb.window_time);
  REQUIRE(fa.windows.count("anisotropy") == 1);
  CHECK(fa.windows.at("samples").size() == 3 * fa.n_z() * fa.n_r());
  for (const auto &[name, v] : fa.windows)
    for (std::size_t k = 0; k < v.size(); ++k)
      if (!(std::isnan(v[k]) && std::isnan(fb.windows.at(name)[k])))
        REQUIRE(v[k] == fb.windows.at(name)[k]);
}

TEST_CASE(
  "same seed and threads: bitwise identical; 1 and 2 threads agree to round-off",
  "[dem][threads]")
{
  // Frictional and frictionless: the frictionless kernel computes a thread's
  // interior rows before the others have integrated (advance), the frictional
  // one does not.
  for (const double friction : {0.5, 0.0})
    {
      auto run_with = [friction](int           threads,
                                 std::uint64_t seed,
                                 LoadBalance   balance = LoadBalance::fixed) {
        Scene scene            = small_cell(400, 0.015);
        scene.contact.friction = friction;
        scene.dem.threads      = threads;
        scene.dem.load_balance = balance;
        dem::System     sys(scene, dem::Geometry::from_scene(scene));
        std::mt19937_64 rng(seed);
        dem::populate(sys, scene, rng);
        sys.initialise();
        sys.speed_limit = dem::settling_speed_limit(scene);
        test::run_for(sys, 0.02); // particles fall and collide
        sys.speed_limit = 0;
        sys.start_shearing();
        test::run_for(sys, 0.005);
        std::vector<double>      out;
        const auto              &p = sys.particles;
        std::vector<std::size_t> by_id(p.n_mobile);
        for (std::size_t i = 0; i < p.n_mobile; ++i)
          by_id[p.id[i]] = i;
        for (auto i : by_id)
          out.insert(out.end(),
                     {p.x[i], p.y[i], p.z[i], p.vx[i], p.vy[i], p.vz[i]});
        return out;
      };
      auto worst_difference = [](const std::vector<double> &a,
                                 const std::vector<double> &b) {
        REQUIRE(a.size() == b.size());
        std::pair<double, double> worst{0, 0}; // positions, velocities
        for (std::size_t k = 0; k < a.size(); k += 6)
          for (int q = 0; q < 3; ++q)
            {
              worst.first =
                std::max(worst.first, std::abs(a[k + q] - b[k + q]));
              worst.second =
                std::max(worst.second, std::abs(a[k + 3 + q] - b[k + 3 + q]));
            }
        return worst;
      };
      INFO("friction " << friction);
      const auto a = run_with(1, 5), b = run_with(1, 5), c = run_with(2, 5),
                 c2 = run_with(2, 5), d = run_with(1, 6);
      CHECK(a == b);
      CHECK(c == c2); // the list search and the force sums split over threads
                      // in a fixed order
      const auto [dx, dv] = worst_difference(a, c);
      INFO("1 vs 2 threads: max |dx| = " << dx << " m, max |dv| = " << dv
                                         << " m/s");
      CHECK(
        dx <
        1e-12); // positions are ~0.1 m: round-off, not a different trajectory
      CHECK(dv < 1e-9);
      CHECK(a != d); // the seed matters
      // The adaptive balance moves rows between the threads as their speed
      // varies: the same trajectory to round-off, not bitwise.
      const auto e        = run_with(2, 5, LoadBalance::adaptive);
      const auto [ex, ev] = worst_difference(a, e);
      INFO("1 thread vs 2 adaptive: max |dx| = " << ex << " m, max |dv| = "
                                                 << ev << " m/s");
      CHECK(ex < 1e-12);
      CHECK(ev < 1e-9);
    }
}

TEST_CASE("adaptive load balance: shares follow the threads' speed",
          "[dem][threads]")
{
  // Thread 1 twice as slow for the same counted work: the shares go half-way to
  // (2/3, 1/3) at each split and converge there.
  std::vector<double> share = {0.5, 0.5};
  share                     = dem::adapt_shares(share, {100, 100}, {1.0, 2.0});
  CHECK(share[0] == Approx(0.5 * 0.5 + 0.5 * 2.0 / 3.0).epsilon(1e-12));
  CHECK(share[0] + share[1] == Approx(1.0).epsilon(1e-12));
  for (int k = 0; k < 40; ++k)
    {
      // each split gives the threads work in proportion to the shares; their
      // busy time is that work over their speeds (1 and 0.5 units per second)
      const std::vector<double> cost = {300 * share[0], 300 * share[1]};
      share = dem::adapt_shares(share, cost, {cost[0] / 1.0, cost[1] / 0.5});
    }
  CHECK(share[0] == Approx(2.0 / 3.0).epsilon(1e-9));
  CHECK(share[1] == Approx(1.0 / 3.0).epsilon(1e-9));
  // Nothing measured yet (a thread without busy time): unchanged.
  CHECK(dem::adapt_shares({0.6, 0.4}, {100, 100}, {1.0, 0.0}) ==
        std::vector<double>{0.6, 0.4});
}

TEST_CASE(
  "guards: a particle leaving the domain or turning NaN stops the run, naming it",
  "[dem][guards]")
{
  Scene scene       = test::free_space_scene();
  scene.dem.gravity = 9.81;
  for (const bool nan : {false, true})
    {
      dem::System sys(scene, dem::Geometry::from_scene(scene));
      test::add_mobile(sys, 0.3, 0.3, 0.01, 1e-3, 2000);
      test::add_mobile(
        sys, 0.6, 0.6, 0.01, 1e-3, 2000, 0, 0, nan ? std::nan("") : 1e5);
      test::finish(sys);
      const auto fault = sys.advance(100);
      REQUIRE(fault);
      INFO(fault.message);
      CHECK(fault.message.find("particle 1 ") != std::string::npos);
      CHECK(fault.message.find(nan ? "NaN" : "outside the domain") !=
            std::string::npos);
      CHECK(fault.message.find("at t = ") != std::string::npos);
    }
}

TEST_CASE(
  "guards: an overlap beyond the limit stops the run, naming both particles, on 1 and 2 threads",
  "[dem][guards]")
{
  // Head-on at 1 m/s each with the seed's k = 100 N/m: the peak overlap would
  // be v_rel sqrt(m_eff / k) = 41 % of the radius, far above the 5 % limit.
  for (const int threads : {1, 2})
    {
      Scene scene       = test::free_space_scene();
      scene.dem.threads = threads;
      dem::System sys(scene, dem::Geometry::from_scene(scene));
      test::add_mobile(sys, 0.3, 0.3, 0.5, 1e-3, 2000, 1.0);
      test::add_mobile(sys, 0.3022, 0.3, 0.5, 1e-3, 2000, -1.0);
      test::finish(sys);
      const auto fault = sys.advance(1000);
      REQUIRE(fault);
      INFO(fault.message);
      CHECK(fault.message.find("overlap of ") != std::string::npos);
      CHECK(fault.message.find("particle 0") != std::string::npos);
      CHECK(fault.message.find("particle 1") != std::string::npos);
      CHECK(fault.message.find("limit 5 %") != std::string::npos);
      // Stopped at the first step beyond 5 %, not at the peak.
      CHECK(sys.peak_overlap > 0.05);
      CHECK(sys.peak_overlap < 0.10);
      // The run can go on after the caller dealt with it (no stale message).
      sys.overlap_limit = 1.0;
      CHECK_FALSE(sys.advance(10));
    }
}

TEST_CASE(
  "snapshot: walls and glued particles carry the weight of a packing at rest",
  "[dem][snapshot]")
{
  Scene scene                            = small_cell(300, 0.006);
  scene.contact.friction                 = 0;
  scene.drive.rotation_rate              = 0; // nothing moves: a static packing
  scene.dem.end_time                     = 0.02;
  scene.dem.snapshot_interval            = 0.02;
  scene.dem.vtu_interval                 = 0.01;
  scene.dem.checkpoint_interval          = 0;
  scene.particles.settle_energy_fraction = 1e-5;
  scene.text                             = "test scene";
  dem::RunOptions options;
  options.quiet            = true;
  options.output_directory = test::temp_dir("snapshot");
  averaging::run_with_averaging(scene, options);
  Hdf5File   f(options.output_directory + "/snapshots/snapshot_000001.h5",
             Hdf5File::Mode::read);
  const auto ids    = f.read_int64("/particles/id");
  const auto motion = f.read_uint8("/particles/motion");
  const auto radius = f.read_double("/particles/radius");
  REQUIRE(f.dims("/particles/position") ==
          std::vector<std::uint64_t>{ids.size(), 3});
  const std::int64_t n_mobile = f.read_attribute_int64("n_mobile");
  double             weight   = 0;
  for (std::size_t k = 0; k < ids.size(); ++k)
    if (motion[k] == 0)
      weight +=
        sphere_mass(radius[k], scene.particles.density) * scene.dem.gravity;
  const auto pair    = f.read_int64("/contacts/pair");
  const auto force   = f.read_double("/contacts/force");
  const auto branch  = f.read_double("/contacts/branch");
  double     carried = 0;
  for (std::size_t c = 0; c < pair.size() / 2; ++c)
    {
      REQUIRE(pair[2 * c] < n_mobile);
      const double b =
        std::hypot(branch[3 * c], branch[3 * c + 1], branch[3 * c + 2]);
      CHECK(b > 0);
      CHECK(b < 2 * scene.particles.radius_max);
      if (pair[2 * c + 1] < 0 || pair[2 * c + 1] >= n_mobile)
        carried += force[3 * c + 2]; // wall or glued
    }
  INFO("weight " << weight << " N, carried by walls and glued particles "
                 << carried << " N");
  CHECK(carried == Approx(weight).epsilon(0.02));

  // ParaView output: two VTU files with every real particle, listed in the PVD.
  std::ifstream     vtu(options.output_directory + "/vtu/particles_000002.vtu");
  std::stringstream text;
  text << vtu.rdbuf();
  CHECK(text.str().find("NumberOfPoints=\"" + std::to_string(ids.size()) +
                        "\"") != std::string::npos);
  CHECK(text.str().find("</VTKFile>") != std::string::npos);
  std::ifstream     pvd(options.output_directory + "/vtu/particles.pvd");
  std::stringstream collection;
  collection << pvd.rdbuf();
  CHECK(collection.str().find("file=\"particles_000001.vtu\"") !=
        std::string::npos);
  CHECK(collection.str().find("file=\"particles_000002.vtu\"") !=
        std::string::npos);
  CHECK(collection.str().find("part=\"1\" file=\"walls.vtu\"") !=
        std::string::npos);
  // VTK's own reader (ParaView's) reads the binary file: the radii as in the
  // snapshot, and walls that enclose the cell (R_i to R_o, the bottom at z =
  // 0).
  const std::string script = options.output_directory + "/read_vtu.py";
  std::ofstream(script)
    << "import sys, vtk\n"
       "from vtk.util.numpy_support import vtk_to_numpy\n"
       "def read(name):\n"
       "    r = vtk.vtkXMLUnstructuredGridReader()\n"
       "    r.SetFileName('"
    << options.output_directory
    << "/vtu/' + name)\n"
       "    r.Update()\n"
       "    return r.GetOutput()\n"
       "p = read('particles_000002.vtu')\n"
       "radius = vtk_to_numpy(p.GetPointData().GetArray('radius'))\n"
       "w = read('walls.vtu')\n"
       "b = w.GetBounds()\n"
       "ok = p.GetNumberOfPoints() == "
    << ids.size() << " and abs(radius.sum() - " << std::setprecision(17) <<
    [&] {
      double s = 0;
      for (double a : radius)
        s += a;
      return s;
    }()
    << ") < 1e-12\n"
       "ok = ok and w.GetNumberOfCells() > 0 and abs(b[4]) < 1e-12\n"
       "ok = ok and abs(max(b[1], b[3]) - "
    << scene.geometry.outer_radius
    << ") < 1e-9\n"
       "sys.exit(0 if ok else 1)\n";
  CHECK(std::system(("/usr/bin/python3 '" + script + "'").c_str()) == 0);
}

TEST_CASE(
  "a settled packing at rest: sigma_zz(z) against the weight of the material above",
  "[dem][averaging][lithostatic]")
{
  Scene scene =
    small_cell(0, 0.012); // as many particles as fill 12 mm (~2,000)
  scene.geometry.sector_angle            = 15;
  scene.averaging.dz                     = 0.002;
  scene.contact.friction                 = 0;
  scene.drive.rotation_rate              = 0;
  scene.particles.settle_energy_fraction = 1e-5;
  scene.dem.end_time                     = 0.04;
  scene.dem.snapshot_interval            = 0.02;
  scene.dem.checkpoint_interval          = 0;
  scene.text                             = "test scene";
  scene.averaging.sample_interval =
    0.02;                             // online samples at the snapshot steps,
  scene.averaging.block_interval = 0; // each its own block
  dem::RunOptions options;
  options.quiet            = true;
  options.output_directory = test::temp_dir("lithostatic");
  const auto       summary = averaging::run_with_averaging(scene, options);
  const FieldsData f =
    averaging::average_snapshots(scene, options.output_directory);
  // Online (accumulated while the DEM ran) and offline (from the snapshots)
  // agree exactly.
  REQUIRE(summary.averaging_samples == 2);
  CHECK(expect_same_fields(f, read_fields(summary.fields_file)) > 1000);
  CHECK(f.fields.count("fabric_zz") == 1);
  CHECK(f.fields.count("coordination") == 1);
  const double dz    = f.z[1] - f.z[0];
  double       worst = 0, sum = 0, sum2 = 0, p_ratio = 0;
  int          bins = 0;
  for (std::size_t ir = 0; ir < f.n_r(); ++ir)
    {
      if (f.r[ir] < scene.geometry.inner_radius + 0.01 ||
          f.r[ir] > scene.geometry.outer_radius - 0.01)
        continue;
      for (std::size_t iz = 1; iz < f.n_z(); ++iz)
        {
          // Weight per area above the bin centre: half this bin plus every bin
          // above.
          double above = 0.5 * f.at("density", iz, ir) * dz;
          for (std::size_t k = iz + 1; k < f.n_z(); ++k)
            above += f.at("density", k, ir) * dz;
          const double lithostatic = above * scene.dem.gravity;
          if (f.z[iz] > 0.6 * scene.geometry.fill_height)
            continue; // the rough surface layer
          const double dev = f.at("sigma_zz", iz, ir) / lithostatic - 1;
          p_ratio += f.at("pressure", iz, ir) / lithostatic;
          worst = std::max(worst, std::abs(dev));
          sum += dev;
          sum2 += dev * dev;
          ++bins;
        }
    }
  REQUIRE(bins > 20);
  const double rms = std::sqrt(sum2 / bins);
  INFO("interior bins " << bins
                        << ": mean deviation of sigma_zz from rho g (H - z) "
                        << sum / bins << ", rms " << rms << ", worst "
                        << worst);
  // The walls carry a little (Janssen), so the mean sits near 0; one bin holds
  // ~20 particles of a static packing, whose force chains scatter by
  // ~1/sqrt(20) ~ 0.2.
  CHECK(std::abs(sum / bins) < 0.05);
  CHECK(rms < 0.3);
  // p = (s_rr + s_phiphi + s_zz)/3 against rho g (H - z): (1 + 2 K)/3 times the
  // weight, K the ratio of horizontal to vertical stress at rest. Frictionless
  // spheres hold no shear at rest, so K ~ 1 (measured: mean p ratio 0.998 over
  // the interior bins).
  const double p_mean = p_ratio / bins;
  INFO("mean p / (rho g (H - z)) over the interior bins: " << p_mean);
  CHECK(p_mean == Approx(1.0).margin(0.05));

  // Gaussian coarse graining of the same snapshots: the fields should barely
  // depend on the width for d/4 <= w <= d (the plateau). Compared at interior
  // points (two diameters from the walls, below the rough surface) with w = d
  // as the reference.
  Scene cg            = scene;
  cg.averaging.kernel = AveragingKernel::gaussian;
  cg.averaging.dr = cg.averaging.dz = 1e-3;
  const double            d         = 2 * scene.particles.mean_radius;
  std::vector<FieldsData> by_width;
  for (double w : {d / 4, d / 2, d})
    {
      cg.averaging.width = w;
      by_width.push_back(
        averaging::average_snapshots(cg, options.output_directory));
    }
  const FieldsData &ref = by_width.back();
  for (int k = 0; k < 2; ++k)
    {
      for (const char *name : {"density", "pressure"})
        {
          double sum_ref = 0, sum = 0, sum_dev2 = 0, sum_ref2 = 0;
          int    points = 0;
          for (std::size_t iz = 0; iz < ref.n_z(); ++iz)
            for (std::size_t ir = 0; ir < ref.n_r(); ++ir)
              {
                if (ref.r[ir] < scene.geometry.inner_radius + 2 * d ||
                    ref.r[ir] > scene.geometry.outer_radius - 2 * d ||
                    ref.z[iz] < 2 * d ||
                    ref.z[iz] > 0.6 * scene.geometry.fill_height)
                  continue;
                const double a = by_width[k].at(name, iz, ir),
                             b = ref.at(name, iz, ir);
                sum += a;
                sum_ref += b;
                sum_dev2 += (a - b) * (a - b);
                sum_ref2 += b * b;
                ++points;
              }
          REQUIRE(points > 100);
          const double mean_change = sum / sum_ref - 1,
                       rms_change  = std::sqrt(sum_dev2 / sum_ref2);
          INFO("w = d/" << (k == 0 ? 4 : 2) << " against w = d, " << name
                        << " at " << points << " interior points: mean "
                        << mean_change << ", rms " << rms_change);
          // Measured (2,000 particles, 15 degree sector): the means move by
          // 0.3-4 %; point by point w = d/2 differs from w = d by 5 % (density)
          // and 8 % (pressure) rms, w = d/4 by 26 % and 20 %: a torus of
          // cross-section (d/4)^2 holds a few particles of one static packing,
          // so its values still show the particle structure.
          CHECK(std::abs(mean_change) < 0.06);
          CHECK(rms_change < (k == 0 ? 0.35 : 0.12));
        }
    }
}
