// interop/ (issue #7): the LAMMPS dump reader, the LAMMPS and MercuryDPM
// import, the messages for malformed dumps, and the round trip with LAMMPS on
// the box.
#include <catch2/catch.hpp>
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/scene_parameters.h"
#include "averaging/averaging.h"
#include "common/contact_law.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/lammps_dump.h"
#include "common/scene.h"
#include "dem/preparation.h"
#include "dem_fixtures.h"
#include "interop/export_lammps.h"
#include "interop/import.h"

using namespace shearband;
namespace fs = std::filesystem;

namespace
{

  fs::path
  scratch(const std::string &name)
  {
    const fs::path d =
      shearband::test::scratch_root() / ("shearband_interop_" + name);
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }

  std::string
  write(const fs::path &p, const std::string &text)
  {
    std::ofstream(p) << text;
    return p.string();
  }

  Scene
  box_scene(double lx = 0.01, double ly = 0.01)
  {
    Scene s;
    s.name                 = "interop";
    s.geometry.type        = GeometryType::box;
    s.geometry.box_lx      = lx;
    s.geometry.box_ly      = ly;
    s.geometry.fill_height = 0.01;
    s.particles.radius_min = s.particles.radius_max = s.particles.mean_radius =
      1e-3;
    s.averaging.dr = s.averaging.dz = 0.0025;
    s.averaging.block_interval      = 0;
    s.dem.time_step                 = 1e-5;
    return s;
  }

  // Two snapshots, columns shuffled, diameter instead of radius, with type and
  // mass.
  const char *two_snapshots =
    "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n"
    "ITEM: ATOMS z type id diameter x y vz vy vx\n"
    "0.003 1 7 0.002 0.001 0.002 0.5 0.25 0.125\n"
    "0.004 2 3 0.0018 0.009 0.005 0 0 0\n"
    "ITEM: TIMESTEP\n200\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n"
    "ITEM: ATOMS z type id diameter x y vz vy vx\n"
    "0.005 1 7 0.002 0.0015 0.0025 -1 0 0\n";

  int
  run_cli(const std::vector<std::string> &args, std::string *err_text = nullptr)
  {
    std::ostringstream out, err;
    const int          status = cli::run(args, out, err);
    if (err_text)
      *err_text = err.str();
    return status;
  }

  // Mean over x of an xz field at height index iz, and the standard error of
  // that mean from the per-bin standard errors (bins independent).
  void
  row_mean(const FieldsData  &f,
           const std::string &name,
           std::size_t        iz,
           double            &mean,
           double            &se)
  {
    const auto       &v   = f.fields.at(name);
    const auto       &s   = f.fields.at(name + "_stderr");
    double            sum = 0, var = 0;
    const std::size_t n = f.n_r();
    for (std::size_t ir = 0; ir < n; ++ir)
      {
        sum += v[iz * n + ir];
        var += s[iz * n + ir] * s[iz * n + ir];
      }
    mean = sum / n;
    se   = std::sqrt(var) / n;
  }

} // namespace

TEST_CASE("interop: LAMMPS dump reader and import", "[interop]")
{
  const fs::path dir = scratch("reader");

  SECTION("every snapshot, any column order, diameter, box bounds")
  {
    const auto snaps =
      lammps::read_dump_file(write(dir / "a.dump", two_snapshots));
    REQUIRE(snaps.size() == 2);
    CHECK(snaps[0].timestep == 100);
    CHECK(snaps[1].timestep == 200);
    CHECK(std::isnan(snaps[0].time));
    CHECK(snaps[0].boundary == "pp pp fm");
    CHECK(snaps[0].hi[2] == 0.02);
    const auto p = lammps::particles_of(snaps[0], "a.dump");
    REQUIRE(p.size() == 2);
    CHECK(p.id[0] == 7);
    CHECK(p.type[1] == 2);
    CHECK(p.radius[0] == 0.001);
    CHECK(p.radius[1] == 0.0009);
    CHECK(p.position[0] == 0.001);
    CHECK(p.position[1] == 0.002);
    CHECK(p.position[2] == 0.003);
    CHECK(p.velocity[0] == 0.125);
    CHECK(p.velocity[1] == 0.25);
    CHECK(p.velocity[2] == 0.5);
    CHECK(!p.has_omega);
  }

  SECTION("scaled coordinates, ITEM: TIME, no velocities")
  {
    const auto snaps = lammps::read_dump_file(write(
      dir / "s.dump",
      "ITEM: TIME\n0.25\nITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp fm\n-0.01 0.01\n0 0.04\n0 0.02\n"
      "ITEM: ATOMS id xs ys zs radius\n1 0.75 0.5 0.25 0.001\n"));
    CHECK(snaps[0].time == 0.25);
    const auto p = lammps::particles_of(snaps[0], "s.dump");
    CHECK(p.position[0] == Approx(0.005).epsilon(1e-14));
    CHECK(p.position[1] == Approx(0.02).epsilon(1e-14));
    CHECK(p.position[2] == Approx(0.005).epsilon(1e-14));
    CHECK(!p.has_velocity);
    CHECK(p.velocity[0] == 0);
  }

  SECTION("dump_modify units yes: ITEM: UNITS si before each snapshot")
  {
    const std::string text =
      "ITEM: UNITS\nsi\nITEM: TIME\n0.25\nITEM: TIMESTEP\n5\nITEM: NUMBER OF ATOMS\n1\n"
      "ITEM: BOX BOUNDS pp pp fm\n-0.01 0.01\n0 0.04\n0 0.02\nITEM: ATOMS id x y z radius\n"
      "1 0.005 0.02 0.005 0.001\n";
    const std::string file = write(dir / "u.dump", text + text);
    CHECK(lammps::dump_kind(file) == lammps::DumpKind::atoms);
    const auto snaps = lammps::read_dump_file(file);
    REQUIRE(snaps.size() == 2);
    CHECK(snaps[1].time == 0.25);
    CHECK(snaps[1].timestep == 5);
  }

  SECTION("gzip: the same snapshots; particles/initial file takes the last one")
  {
    const std::string gz = (dir / "a.dump.gz").string();
    gzFile            f  = gzopen(gz.c_str(), "wb");
    REQUIRE(f != nullptr);
    gzputs(f, two_snapshots);
    gzclose(f);
    const auto snaps = lammps::read_dump_file(gz);
    REQUIRE(snaps.size() == 2);
    CHECK(lammps::particles_of(snaps[1], gz).position[2] == 0.005);
    const auto last =
      dem::read_lammps_dump(gz); // dem/preparation through the same reader
    REQUIRE(last.size() == 1);
    CHECK(last[0].id == 7);
    CHECK(last[0].vz == -1);
    CHECK(last[0].radius == 0.001);
  }

  SECTION("branch vectors: minimum image in the box, rotated image in a sector")
  {
    const Scene  box   = box_scene();
    const double xi[3] = {0.0005, 0.0095, 0.001},
                 xj[3] = {0.0095, 0.0005, 0.002};
    double l[3];
    interop::branch_vector(box, xi, xj, l);
    CHECK(l[0] == Approx(-0.001).epsilon(1e-12));
    CHECK(l[1] == Approx(0.001).epsilon(1e-12));
    CHECK(l[2] == Approx(0.001).epsilon(1e-12));
    Scene ring;
    ring.geometry.sector_angle = 30;
    const double r             = 0.05,
                 e             = 0.001 /
                     r; // two particles 1 mm of arc across the plane phi = 0
    const double a[3] = {r * std::cos(e / 2), r * std::sin(e / 2), 0.01};
    const double phi  = 30 * pi / 180 - e / 2;
    const double b[3] = {r * std::cos(phi), r * std::sin(phi), 0.01};
    interop::branch_vector(ring, a, b, l);
    CHECK(std::hypot(l[0], l[1]) ==
          Approx(2 * r * std::sin(e / 2)).epsilon(1e-9));
  }

  SECTION(
    "contacts of dump local: unnamed columns, zero forces dropped, pairs once, stress of one contact")
  {
    // Two spheres of radius 1 mm stacked across the periodic x boundary,
    // overlapping by 0.1 mm, and one neighbour pair without force (a pair/local
    // line with f = 0).
    const Scene scene = box_scene();
    write(
      dir / "p.dump",
      "ITEM: TIME\n0\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n"
      "ITEM: ATOMS id x y z radius vx vy vz\n"
      "1 0.0005 0.005 0.004 0.001 0 0 0\n2 0.0086 0.005 0.004 0.001 0 0 0\n3 0.005 0.005 0.008 0.001 0 0 0\n");
    write(
      dir / "c.dump",
      "ITEM: TIME\n0\nITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n3\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n"
      "ITEM: ENTRIES c_ids[1] c_ids[2] c_f[1] c_f[2] c_f[3]\n"
      "1 2 0.012 0 0\n2 1 -0.012 0 0\n1 3 0 0 0\n");
    const auto frames = interop::lammps_frames(scene,
                                               {(dir / "p.dump").string()},
                                               {(dir / "c.dump").string()});
    REQUIRE(frames.size() == 1);
    const auto &fr = frames[0];
    REQUIRE(
      fr.pair.size() ==
      2); // one contact: the mirror line and the force-free pair are dropped
    CHECK(fr.pair[0] == 1);
    CHECK(fr.pair[1] == 2);
    CHECK(fr.branch[0] ==
          Approx(-0.0019).epsilon(
            1e-12)); // through the boundary, from 1 to 2's image
    CHECK(fr.force[0] == 0.012);
    // The contact stress integrates to -f (x) l over the box: sum sigma_xx V =
    // 0.012 N x 0.0019 m.
    averaging::Averager avg(scene);
    averaging::add_frame(avg, fr, "test");
    const FieldsData f   = avg.finish();
    double           sum = 0;
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r();
           ++ir) // bins without particles have no stress (NaN); the branch
                 // avoids them
        if (std::isfinite(f.at("sigma_xx", iz, ir)))
          sum += f.at("sigma_xx", iz, ir) * avg.cell_volume(ir);
    CHECK(sum == Approx(0.012 * 0.0019).epsilon(1e-12));
  }
}

TEST_CASE("interop: MercuryDPM .data and .fstat", "[interop]")
{
  // A hand-made 3-d step (the format of DPMBase::outputXBallsData and
  // writeFstatHeader / BaseInteraction::writeToFStat): particle 0 on the bottom
  // wall, particle 1 on top of particle 0. The pair appears twice (once per
  // particle, n and t negated), the wall line with the flipped normal
  // MercuryDPM writes for walls.
  const fs::path dir = scratch("mercury");
  const double   a = 0.001, delta = 1e-5,
               g = 0.002 - delta; // centre distance of the pair
  std::ostringstream data, fstat;
  data.precision(17);
  fstat.precision(17);
  data << "2 0.5 0 0 0 0.01 0.01 0.02\n"
       << "0.005 0.005 " << a - delta << " 0.1 0 0 " << a << " 0 0 0 0 0 0 0\n"
       << "0.005 0.005 " << a - delta + g << " 0.2 0 0 " << a
       << " 0 0 0 0 0 0 0\n";
  const double c_pair = a - delta + 0.5 * g;
  fstat << "# 0.5 0\n# 0 0 0 0.01 0.01 0.02\n# 0.001 0.001 0 0 0 0\n"
        << "0.5 0 1 0.005 0.005 " << c_pair << " " << delta
        << " 0 0.003 0 0 0 -1 0 0 0\n"
        << "0.5 1 0 0.005 0.005 " << c_pair << " " << delta
        << " 0 0.003 0 0 0 1 0 0 0\n"
        << "0.5 0 -1 0.005 0.005 0 " << delta << " 0 0.006 0 0 0 -1 0 0 0\n";
  const std::string d = write(dir / "run.data", data.str()),
                    f = write(dir / "run.fstat", fstat.str());
  const Scene scene   = box_scene();
  const auto  frames  = interop::mercury_frames(scene, {d}, {f});
  REQUIRE(frames.size() == 1);
  const auto &fr = frames[0];
  CHECK(fr.time == 0.5);
  REQUIRE(fr.id.size() == 2);
  CHECK(fr.velocity[3] == 0.2);
  REQUIRE(fr.pair.size() == 4); // the pair once, the wall contact once
  // The pair: force on 0 points down (away from 1), branch from 0 to 1 points
  // up.
  CHECK(fr.pair[0] == 0);
  CHECK(fr.pair[1] == 1);
  CHECK(fr.force[2] == Approx(-0.003).epsilon(1e-12));
  CHECK(fr.branch[2] == Approx(g).epsilon(1e-12));
  // The wall: force on 0 up (the normal is oriented by the geometry), branch to
  // the contact point.
  CHECK(fr.pair[3] == -1);
  CHECK(fr.force[5] == Approx(0.006).epsilon(1e-12));
  CHECK(fr.branch[5] == Approx(-(a - delta)).epsilon(1e-12));
  // Through the averaging: sum sigma_zz V = f l of both contacts (compression
  // positive).
  averaging::Averager avg(scene);
  averaging::add_frame(avg, fr, d);
  const FieldsData fields = avg.finish();
  double           sum    = 0;
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r();
         ++ir) // one particle per bin: no kinetic part; empty bins NaN
      if (std::isfinite(fields.at("sigma_zz", iz, ir)))
        sum += fields.at("sigma_zz", iz, ir) * avg.cell_volume(ir);
  CHECK(sum == Approx(0.003 * g + 0.006 * (a - delta)).epsilon(1e-12));

  SECTION("a truncated .data step names the file and the line")
  {
    const std::string bad =
      write(dir / "bad.data",
            "3 0.5 0 0 0 0.01 0.01 0.02\n0.005 0.005 0.001 0 0 0 0.001\n");
    try
      {
        interop::mercury_frames(scene, {bad}, {});
        FAIL("no error");
      }
    catch (const InputError &e)
      {
        CHECK_THAT(e.what(),
                   Catch::Contains("bad.data") && Catch::Contains("line 3") &&
                     Catch::Contains("1 of 3"));
      }
  }
}

TEST_CASE(
  "interop: malformed dumps give exit 2 and one line naming the file and the line",
  "[interop]")
{
  const fs::path    dir   = scratch("malformed");
  const std::string scene = write(
    dir / "box.prm",
    "subsection geometry\n set type = box\n set box size = 0.01, 0.01\nend\n"
    "subsection dem\n set time step = 1e-5\nend\n");
  const std::string head =
    "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n";
  struct Case
  {
    const char *name;
    std::string text;
    const char *line;
    const char *what;
  };
  std::vector<Case> cases = {
    {"truncated",
     head + "ITEM: ATOMS id x y z radius\n1 0.001 0.001 0.001 0.001\n",
     "line 11",
     "truncated snapshot"},
    {"missing_column",
     head + "ITEM: ATOMS id x y z\n1 0.001 0.001 0.001\n2 0.003 0.001 0.001\n",
     "line 1",
     "no column 'radius'"},
    {"wrong_count",
     head + "ITEM: ATOMS id x y z radius\n1 0.001 0.001 0.001 0.001\n" +
       head.substr(0, 14) + "ITEM: NUMBER OF ATOMS\n1\n",
     "line 11",
     "the ITEM: NUMBER OF line says 2, the snapshot has 1"},
    {"non_numeric",
     head +
       "ITEM: ATOMS id x y z radius\n1 0.001 0.001 0.001 0.001\n2 0.003 abc 0.001 0.001\n",
     "line 11",
     "column 'y': 'abc' is not a number"},
  };
  cases.push_back(
    {"too_many_rows",
     head +
       "ITEM: ATOMS id x y z radius\n1 0.001 0.001 0.001 0.001\n2 0.003 0.001 0.001 0.001\n"
       "3 0.005 0.001 0.001 0.001\n",
     "line 12",
     "more rows than the 2 atoms"});
  cases.push_back(
    {"units_real",
     "ITEM: UNITS\nreal\n" + head + "ITEM: ATOMS id x y z radius\n",
     "line 2",
     "units 'real': shearband reads dumps in LAMMPS units si"});
  for (const auto &c : cases)
    {
      SECTION(c.name)
      {
        const std::string file =
          write(dir / (std::string(c.name) + ".dump"), c.text);
        std::string err;
        CHECK(
          run_cli(
            {"average", file, "--scene", scene, "-o", (dir / "out").string()},
            &err) == 2);
        CHECK_THAT(err,
                   Catch::Contains(file) && Catch::Contains(c.line) &&
                     Catch::Contains(c.what));
        CHECK(std::count(err.begin(), err.end(), '\n') == 1);
        CHECK(!fs::exists(dir / "out" / "fields.h5"));
      }
    }
}

TEST_CASE("interop: round trip with LAMMPS on the box scene",
          "[interop][lammps]")
{
  // The box of ../shared/bench/lammps/ scaled down to 1000 spheres (d = 2.2 mm,
  // k = 120 N/m, gamma_n = 0.0112 kg/s, dt = 1e-5 s) in 22 mm x 22 mm:
  // export-lammps writes the deck, lmp settles the packing (0.3 s) and runs
  // 0.05 s with dumps every 1 ms; the embedded engine starts from LAMMPS'
  // settled packing (particles/initial file) and runs the same 0.05 s. Density
  // and pressure profiles p(z) (means over x) must agree within their standard
  // errors, away from the bottom bin (LAMMPS' wall contacts are not in compute
  // pair/local, so that bin's stress is incomplete on the import side).
  if (std::system("command -v lmp > /dev/null 2>&1") != 0)
    FAIL(
      "lmp (Debian package 'lammps') is not installed: run scripts/install-deps.sh");
  const fs::path    dir   = scratch("roundtrip");
  const std::string scene = write(
    dir / "box_small.prm",
    "subsection geometry\n set type = box\n set box size = 0.022, 0.022\n set fill height = 0.02\nend\n"
    "subsection particles\n set number = 1000\n set mean radius = 0.0011\n set radius min = 0.0011\n"
    " set radius max = 0.0011\n set density = 2000\n set settle max time = 0.3\nend\n"
    "subsection contact\n set normal stiffness = 120\n set normal damping = 0.0112\n set friction = 0\nend\n"
    "subsection dem\n set time step = 1e-5\n set skin = 0.0003\n set end time = 0.05\n set checkpoint interval = 0\nend\n"
    "subsection averaging\n set start time = 0.001\n set dr = 0.0022\n set dz = 0.0022\n set sample interval = 0.001\n"
    " set block interval = 0.005\nend\n");
  const std::string deck = (dir / "lammps").string();
  REQUIRE(run_cli({"export-lammps", scene, deck}) == 0);
  REQUIRE(std::system(
            ("cd '" + deck + "' && lmp -in in.shearband -log none -screen none")
              .c_str()) == 0);
  REQUIRE(run_cli({"average",
                   deck + "/particles.dump",
                   deck + "/contacts.dump",
                   "--scene",
                   scene,
                   "-o",
                   (dir / "imported").string()}) == 0);
  REQUIRE(run_cli({"dem",
                   scene,
                   "-q",
                   "-o",
                   (dir / "embedded").string(),
                   "--set",
                   "particles/initial file=" + deck + "/settled.dump"}) == 0);
  const FieldsData a = read_fields((dir / "imported" / "fields.h5").string());
  const FieldsData b = read_fields((dir / "embedded" / "fields.h5").string());
  REQUIRE(a.r == b.r); // the same grid
  REQUIRE(a.z == b.z);
  CHECK(a.numbers.at("samples") == 50);
  CHECK(b.numbers.at("samples") == 50);
  std::size_t compared = 0;
  for (std::size_t iz = 1; iz < a.n_z(); ++iz)
    {
      double rho_a, se_rho_a, rho_b, se_rho_b, p_a, se_p_a, p_b, se_p_b;
      row_mean(a, "density", iz, rho_a, se_rho_a);
      row_mean(b, "density", iz, rho_b, se_rho_b);
      if (!(rho_a > 0.5 * 1340))
        continue; // the bulk only: below the free surface
      row_mean(a, "pressure", iz, p_a, se_p_a);
      row_mean(b, "pressure", iz, p_b, se_p_b);
      INFO("z = " << a.z[iz] << ": density " << rho_a << " +- " << se_rho_a
                  << " vs " << rho_b << " +- " << se_rho_b << "; pressure "
                  << p_a << " +- " << se_p_a << " vs " << p_b << " +- "
                  << se_p_b << " Pa");
      // Both standard errors positive: a static packing with zero error would
      // make the check vacuous.
      CHECK(se_p_a > 0);
      CHECK(std::abs(rho_a - rho_b) <=
            std::hypot(se_rho_a, se_rho_b) + 1e-9 * rho_a);
      CHECK(std::abs(p_a - p_b) <= std::hypot(se_p_a, se_p_b));
      ++compared;
    }
  CHECK(compared >= 5);
  // Independently of the embedded engine: the imported stress balances the
  // weight. At rest sigma_zz(z) = g * integral of rho above z; with the bin
  // densities (midpoint rule, bins of one diameter, layered packing) the two
  // agree to a few per cent in the bulk (measured 2-4 %); 6 % allowed. Bins
  // next to the free surface are left out.
  std::size_t  balanced = 0;
  const double dz       = a.z[1] - a.z[0];
  for (std::size_t iz = 1; iz + 1 < a.n_z(); ++iz)
    {
      double rho, se, rho_up, se_up, szz = 0;
      row_mean(a, "density", iz, rho, se);
      row_mean(a, "density", iz + 1, rho_up, se_up);
      if (!(rho > 0.5 * 1340 && rho_up > 0.5 * 1340))
        continue;
      double weight = 0.5 * rho * dz;
      for (std::size_t k = iz + 1; k < a.n_z(); ++k)
        {
          double r, e;
          row_mean(a, "density", k, r, e);
          weight += r * dz;
        }
      weight *= 9.81;
      for (std::size_t ir = 0; ir < a.n_r(); ++ir)
        szz += a.at("sigma_zz", iz, ir) / a.n_r();
      INFO("z = " << a.z[iz] << ": imported sigma_zz " << szz
                  << " Pa, weight above " << weight << " Pa");
      CHECK(std::abs(szz - weight) <= 0.06 * weight);
      ++balanced;
    }
  CHECK(balanced >= 4);
  // The bottom bin shows the missing wall contacts: the import's pressure there
  // is lower.
  double p0a, s0a, p0b, s0b;
  row_mean(a, "pressure", 0, p0a, s0a);
  row_mean(b, "pressure", 0, p0b, s0b);
  CHECK(p0a < p0b - 5 * std::hypot(s0a, s0b));
}

TEST_CASE("interop: round trip with LIGGGHTS on a small split-bottom ring",
          "[interop][liggghts]")
{
  // A full ring (R_i 6 mm, R_s 14 mm, R_o 22 mm, H 8 mm; 1202 mobile spheres
  // and the glued wall particles) exported with STL mesh walls; LIGGGHTS
  // settles it for 0.5 s, writes the settled packing, and shears it for 0.4 s
  // at f_o = 0.25 /s with dumps every 2 ms from 0.1 s. The embedded engine
  // starts from LIGGGHTS' settled packing (the same seed glues the same wall
  // particles) and runs the same 0.4 s. The trajectories part within
  // milliseconds, so the two are compared as two realizations of the same flow.
  if (std::system("command -v liggghts > /dev/null 2>&1") != 0)
    FAIL(
      "liggghts (Debian package 'liggghts') is not installed: run scripts/install-deps.sh");
  const fs::path    dir   = scratch("liggghts");
  const std::string scene = write(
    dir / "ring_small.prm",
    "subsection geometry\n set type = split_bottom\n set inner radius = 0.006\n set split radius = 0.014\n"
    " set outer radius = 0.022\n set fill height = 0.008\n set sector angle = 360\nend\n"
    "subsection particles\n set mean radius = 0.0011\n set radius min = 0.001\n set radius max = 0.0012\n"
    " set settle max time = 0.5\nend\n"
    "subsection drive\n set rotation rate = 0.25\nend\n"
    "subsection dem\n set end time = 0.4\n set checkpoint interval = 0\n set threads = 1\nend\n"
    "subsection averaging\n set start time = 0.1\n set dr = 0.0022\n set dz = 0.0022\n set sample interval = 0.002\n"
    " set block interval = 0.02\nend\n");
  const std::string           deck = (dir / "liggghts").string();
  const interop::ExportResult exported =
    interop::export_lammps(read_scene(scene), deck);
  REQUIRE(exported.engine == "LIGGGHTS");
  // LIGGGHTS 3.8.0 crashes at exit with -screen none: its screen output goes to
  // a file.
  REQUIRE(
    std::system(("cd '" + deck +
                 "' && liggghts -in in.liggghts -log none > liggghts.out 2>&1")
                  .c_str()) == 0);
  char time_step[64];
  std::snprintf(time_step,
                sizeof time_step,
                "dem/time step=%.17g",
                exported.time_step);
  REQUIRE(run_cli({"average",
                   deck + "/particles.dump",
                   deck + "/contacts.dump",
                   "--scene",
                   scene,
                   "-o",
                   (dir / "imported").string(),
                   "--set",
                   time_step}) == 0);
  REQUIRE(run_cli({"dem",
                   scene,
                   "-q",
                   "-o",
                   (dir / "embedded").string(),
                   "--set",
                   "particles/initial file=" + deck + "/settled.dump"}) == 0);
  const FieldsData a = read_fields((dir / "imported" / "fields.h5").string());
  const FieldsData b = read_fields((dir / "embedded" / "fields.h5").string());
  REQUIRE(a.r == b.r);
  REQUIRE(a.z == b.z);
  CHECK(a.numbers.at("samples") == 150);
  CHECK(b.numbers.at("samples") == 150);

  // The same particles: the averaged mass, sum of rho 2 pi r dr dz, agrees to
  // rounding.
  const double dr = a.r[1] - a.r[0], dz = a.z[1] - a.z[0];
  double       mass_a = 0, mass_b = 0;
  for (std::size_t iz = 0; iz < a.n_z(); ++iz)
    for (std::size_t ir = 0; ir < a.n_r(); ++ir)
      {
        mass_a += a.at("density", iz, ir) * 2 * pi * a.r[ir] * dr * dz;
        mass_b += b.at("density", iz, ir) * 2 * pi * b.r[ir] * dr * dz;
      }
  CHECK(mass_a == Approx(mass_b).epsilon(1e-6));

  // The bulk: rows below the free surface, without the bins at the walls
  // (LIGGGHTS' mesh contacts are not in pair/gran/local).
  double      chi2 = 0, p_a = 0, p_b = 0;
  std::size_t bins = 0;
  for (std::size_t iz = 0; iz < a.n_z(); ++iz)
    {
      if (!(a.at("volume_fraction", iz, a.n_r() / 2) > 0.4 &&
            b.at("volume_fraction", iz, b.n_r() / 2) > 0.4))
        continue;
      for (std::size_t ir = 1; ir + 1 < a.n_r(); ++ir)
        {
          const double diff =
            a.at("omega_over_Omega", iz, ir) - b.at("omega_over_Omega", iz, ir);
          const double se = std::hypot(a.at("omega_over_Omega_stderr", iz, ir),
                                       b.at("omega_over_Omega_stderr", iz, ir));
          chi2 += diff * diff / (se * se);
          p_a += a.at("pressure", iz, ir);
          p_b += b.at("pressure", iz, ir);
          ++bins;
        }
    }
  REQUIRE(bins >= 15);
  INFO("omega/Omega chi^2 per bin "
       << chi2 / bins << " over " << bins << " bins; mean pressure "
       << p_a / bins << " Pa (LIGGGHTS) vs " << p_b / bins << " Pa (embedded)");
  // omega/Omega agrees as well as two realizations of the embedded engine do.
  // The block errors are optimistic: the embedded engine's own realizations of
  // this start differ by chi^2 per bin up to about 4, so the limit is twice
  // that (bench/notes/2026-12-18-interop-and-hostile-files.md). A misread
  // column or unit moves omega/Omega by tens of standard errors per bin.
  CHECK(chi2 / bins < 8);
  // The mean pressure of the bulk is set by how the walls' glued particles
  // carry the weight in this 4 d deep cell, which differs between realizations
  // (the same note); a wrong force column or unit in the import is far outside
  // 12 %.
  CHECK(p_a == Approx(p_b).epsilon(0.12));
  // LIGGGHTS' walls turn: the bottom bin at the rotating outer wall moves with
  // it, at the inner wall it stays nearly at rest (the band sits near R_s).
  CHECK(a.at("omega_over_Omega", 0, a.n_r() - 1) > 0.9);
  CHECK(a.at("omega_over_Omega", 0, 0) < 0.2);
  // The band centre at the two lowest heights within the validation target, 0.5
  // d.
  for (std::size_t k = 0; k < 2; ++k)
    {
      INFO("z = " << a.band_z[k] << ": R_c " << a.band_R_c[k]
                  << " (LIGGGHTS) vs " << b.band_R_c[k] << " m");
      CHECK(std::abs(a.band_R_c[k] - b.band_R_c[k]) < 0.5 * 2 * 0.0011);
    }
}

TEST_CASE("interop: export-lammps decks", "[interop]")
{
  const fs::path dir = scratch("export");

  SECTION(
    "box: LAMMPS deck with the converted damping and the dumps the import reads")
  {
    Scene s                     = box_scene(0.02, 0.02);
    s.particles.number          = 50;
    s.contact.normal_stiffness  = 120;
    s.contact.normal_damping    = 0.0112;
    s.dem.end_time              = 0.01;
    s.averaging.sample_interval = 0.001;
    const auto r = interop::export_lammps(s, (dir / "box").string());
    CHECK(r.engine == "LAMMPS");
    CHECK(r.particles == 50);
    CHECK(r.steps == 1000);
    std::ifstream     in(dir / "box" / "in.shearband");
    std::stringstream text;
    text << in.rdbuf();
    // gamma_n / m_eff with m_eff = m/2 of a 1 mm sphere of 2000 kg/m^3
    const double m = sphere_mass(1e-3, 2000);
    CHECK(interop::lammps_pair_damping(s) ==
          Approx(0.0112 / (0.5 * m)).epsilon(1e-14));
    CHECK(interop::lammps_wall_damping(s) == Approx(0.0112 / m).epsilon(1e-14));
    char pair[120];
    std::snprintf(pair,
                  sizeof pair,
                  "pair_style      gran/hooke 120 NULL %.10g NULL 0.0 0",
                  0.0112 / (0.5 * m));
    CHECK_THAT(text.str(),
               Catch::Contains(pair) &&
                 Catch::Contains("boundary        p p fm") &&
                 Catch::Contains(
                   "custom 100 particles.dump id x y z radius vx vy vz") &&
                 Catch::Contains("pair/local fx fy fz cutoff radius"));
  }

  SECTION(
    "split bottom: the LIGGGHTS deck unfolds the sector to the full ring, STL walls at the radii")
  {
    Scene s;
    s.name                  = "ring";
    s.geometry.sector_angle = 90;
    s.geometry.inner_radius =
      0.01; // a small cell: the wall roughness is placed in well under a second
    s.geometry.split_radius = 0.02;
    s.geometry.outer_radius = 0.03;
    s.geometry.fill_height  = 0.006;
    s.particles.number      = 300;
    s.dem.end_time          = 0.1;
    const auto r = interop::export_lammps(s, (dir / "ring").string());
    CHECK(r.engine == "LIGGGHTS");
    // 4 copies of the sector: 300 mobile + the glued particles of the sector,
    // each 4 times
    CHECK(r.particles % 4 == 0);
    CHECK(r.particles > 4 * 300);
    std::ifstream data(dir / "ring" / "particles.data");
    std::string   line;
    std::getline(data, line);
    std::getline(data, line);
    std::getline(data, line);
    CHECK(line == std::to_string(r.particles) + " atoms");
    // Every vertex of the outer cylinder lies on r = R_o. No facet is thin
    // (LIGGGHTS refuses thin facets; an annulus of one ring of radial facets
    // failed) or longer than 1.5 d.
    for (const char *name : {"outer_cylinder.stl", "inner_disk.stl"})
      {
        std::ifstream stl(dir / "ring" / name);
        double        off_radius = 0, smallest_angle = 180, longest_edge = 0;
        std::size_t   vertices = 0;
        std::vector<std::array<double, 3>> facet;
        while (std::getline(stl, line))
          {
            std::istringstream w(line);
            std::string        key;
            double             x, y, z;
            if (!(w >> key && key == "vertex" && w >> x >> y >> z))
              continue;
            off_radius =
              std::max(off_radius,
                       std::abs(std::hypot(x, y) - s.geometry.outer_radius));
            ++vertices;
            facet.push_back({x, y, z});
            if (facet.size() < 3)
              continue;
            for (int k = 0; k < 3; ++k)
              {
                const auto &a = facet[k], &b = facet[(k + 1) % 3],
                           &c     = facet[(k + 2) % 3];
                const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
                             v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
                const double lu =
                  std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
                const double lv =
                  std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
                smallest_angle =
                  std::min(smallest_angle,
                           std::acos((u[0] * v[0] + u[1] * v[1] + u[2] * v[2]) /
                                     (lu * lv)) *
                             180 / pi);
                longest_edge = std::max(longest_edge, lu);
              }
            facet.clear();
          }
        INFO(name << ": " << vertices << " vertices, smallest angle "
                  << smallest_angle << " degrees, longest edge " << longest_edge
                  << " m");
        CHECK(vertices % 3 == 0);
        CHECK(vertices > 0);
        if (std::string(name) == "outer_cylinder.stl")
          CHECK(off_radius < 1e-10);
        CHECK(smallest_angle > 5);
        CHECK(longest_edge < 1.5 * 2 * s.particles.mean_radius);
      }
    for (const char *f : {"in.liggghts",
                          "inner_cylinder.stl",
                          "inner_disk.stl",
                          "outer_ring.stl"})
      CHECK(fs::exists(dir / "ring" / f));
    s.geometry.sector_angle =
      35; // 360/35 is not whole: no full ring from copies
    CHECK_THROWS_AS(interop::export_lammps(s, (dir / "ring35").string()),
                    InputError);
  }

  SECTION("a glued column marks wall particles, which the averaging leaves out")
  {
    const std::string p = write(
      dir / "glued.dump",
      "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n"
      "ITEM: ATOMS id x y z radius vx vy vz v_glued\n1 0.005 0.005 0.004 0.001 0 0 0 0\n2 0.005 0.005 0.001 0.001 0 0 0 1\n");
    const auto frames = interop::lammps_frames(box_scene(), {p}, {});
    REQUIRE(frames.size() == 1);
    CHECK(frames[0].motion[0] == 0);
    CHECK(frames[0].motion[1] == 1);
    averaging::Averager avg(box_scene());
    averaging::add_frame(avg, frames[0], p);
    const FieldsData f    = avg.finish();
    double           mass = 0;
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir)
        mass += f.at("density", iz, ir) * avg.cell_volume(ir);
    CHECK(mass ==
          Approx(sphere_mass(1e-3, 2000)).epsilon(1e-12)); // one mobile sphere
  }
}
