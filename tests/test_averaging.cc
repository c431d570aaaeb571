// Toroidal-bin averaging (DESIGN.md §3): conservation and exact kinematics.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <random>

#include "averaging/averaging.h"
#include "common/contact_law.h"
#include "common/errors.h"
#include "dem_fixtures.h"

using namespace shearband;

namespace
{

  Scene
  cell()
  {
    Scene s;
    s.geometry.type         = GeometryType::split_bottom;
    s.geometry.sector_angle = 30;
    s.geometry.fill_height  = 0.02;
    s.drive.rotation_rate   = 0.01;
    return s;
  }

  struct Cloud
  {
    std::vector<double> x, y, z, vx, vy, vz, a;
    averaging::ParticleSample
    sample() const
    {
      return {x.data(),
              y.data(),
              z.data(),
              vx.data(),
              vy.data(),
              vz.data(),
              a.data(),
              x.size()};
    }
    // A particle at cylindrical (r, phi, z) turning with angular velocity w
    // about z.
    void
    add(double r, double phi, double zz, double radius, double w)
    {
      x.push_back(r * std::cos(phi));
      y.push_back(r * std::sin(phi));
      z.push_back(zz);
      vx.push_back(-w * y.back());
      vy.push_back(w * x.back());
      vz.push_back(0);
      a.push_back(radius);
    }
  };

  // One particle at every bin centre, turning with omega(r, z).
  template <class Omega>
  Cloud
  at_bin_centres(const averaging::Averager &avg, Omega omega)
  {
    Cloud c;
    for (double z : avg.z_centres())
      for (double r : avg.r_centres())
        c.add(r, 0.2, z, 1e-3, omega(r, z));
    return c;
  }

} // namespace

TEST_CASE("averaging: mass, rigid rotation, linear shear, band, block errors",
          "[averaging]")
{
  const Scene  scene = cell();
  const double Omega = 2 * pi * scene.drive.rotation_rate;

  SECTION("the density field integrates to the particle mass")
  {
    averaging::Averager                    avg(scene);
    Cloud                                  c;
    std::mt19937_64                        rng(4);
    std::uniform_real_distribution<double> u(0, 1);
    double                                 total = 0;
    for (int k = 0; k < 3000; ++k)
      {
        const double r =
          std::sqrt(0.0147 * 0.0147 + u(rng) * (0.11 * 0.11 - 0.0147 * 0.0147));
        const double a = 0.78e-3 + u(rng) * 0.78e-3;
        c.add(r, u(rng) * pi / 6, u(rng) * 0.02, a, 0.3 * u(rng));
        total += sphere_mass(a, scene.particles.density);
      }
    avg.add(c.sample());
    const FieldsData f        = avg.finish();
    double           integral = 0;
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir)
        integral += f.at("density", iz, ir) * avg.cell_volume(ir);
    CHECK(integral == Approx(total).epsilon(1e-12));
  }
  SECTION("rigid rotation: omega/Omega = 1 and no strain rate")
  {
    averaging::Averager                    avg(scene);
    Cloud                                  c;
    std::mt19937_64                        rng(5);
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 3000; ++k)
      c.add(
        0.015 + 0.094 * u(rng), u(rng) * pi / 6, 0.02 * u(rng), 1e-3, Omega);
    avg.add(c.sample());
    const FieldsData f    = avg.finish();
    int              bins = 0;
    for (std::size_t b = 0; b < f.fields.at("omega").size(); ++b)
      {
        if (!std::isfinite(f.fields.at("omega")[b]))
          continue;
        ++bins;
        CHECK(f.fields.at("omega_over_Omega")[b] == Approx(1.0).margin(1e-12));
        const double rate = f.fields.at("strain_rate")[b];
        if (std::isfinite(rate))
          CHECK(rate < 1e-12 * Omega);
      }
    CHECK(bins > 200);
    // Momentum: the mass-weighted omega field integrates to sum m omega of the
    // particles.
    double field = 0, particles = 0;
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir)
        {
          const double rho = f.at("density", iz, ir), w = f.at("omega", iz, ir);
          if (rho > 0)
            field += rho * w * avg.cell_volume(ir); // sum m omega, per bin
        }
    for (std::size_t k = 0; k < c.x.size(); ++k)
      particles += sphere_mass(c.a[k], scene.particles.density) * Omega;
    CHECK(field == Approx(particles).epsilon(1e-10));
  }
  SECTION(
    "linear shear omega = c z: gamma_dot = r c / 2 and theta = 90 degrees, exactly")
  {
    averaging::Averager avg(scene);
    const double        c = 3.0; // 1/(m s)
    avg.add(
      at_bin_centres(avg, [&](double, double z) { return c * z; }).sample());
    const FieldsData f = avg.finish();
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir)
        {
          CHECK(f.at("strain_rate", iz, ir) ==
                Approx(0.5 * f.r[ir] * c).epsilon(1e-9));
          CHECK(f.at("d1", iz, ir) == Approx(0).margin(1e-12));
          CHECK(f.at("theta", iz, ir) == Approx(pi / 2).margin(1e-9));
        }
  }
  SECTION("an erf profile: the band fit at every height recovers R_c and W")
  {
    averaging::Averager avg(scene);
    const double        rc = 0.07, w = 0.012;
    avg.add(at_bin_centres(avg, [&](double r, double) {
              return Omega * (0.5 + 0.5 * std::erf((r - rc) / w));
            }).sample());
    const FieldsData f = avg.finish();
    REQUIRE(f.band_z.size() == f.n_z());
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      {
        CHECK(f.band_R_c[iz] == Approx(rc).margin(1e-8));
        CHECK(f.band_W[iz] == Approx(w).margin(1e-8));
      }
    // fields.h5 round trip: what is written is read back unchanged.
    const std::string path =
      (shearband::test::scratch_root() / "shearband_test_fields.h5").string();
    write_fields(path, f);
    const FieldsData back = read_fields(path);
    CHECK(back.r == f.r);
    CHECK(back.z == f.z);
    CHECK(back.band_R_c == f.band_R_c);
    CHECK(back.fields.size() == f.fields.size());
    CHECK(back.fields.at("density") == f.fields.at("density"));
    CHECK(back.coordinates == "rz");
    CHECK(back.Omega == f.Omega);
  }
  SECTION(
    "two blocks: standard error |a - b| / 2; samples within a block are pooled")
  {
    Scene blocked                    = scene;
    blocked.averaging.block_interval = 0.25;
    averaging::Averager avg(blocked);
    // Block 1: t = 0 and 0.1 (omega 0.1 and 0.3 -> mean 0.2); block 2: t = 0.3
    // (0.6).
    avg.add(
      at_bin_centres(avg, [&](double, double) { return 0.1 * Omega; }).sample(),
      {},
      0.0);
    avg.add(
      at_bin_centres(avg, [&](double, double) { return 0.3 * Omega; }).sample(),
      {},
      0.1);
    avg.add(
      at_bin_centres(avg, [&](double, double) { return 0.6 * Omega; }).sample(),
      {},
      0.3);
    CHECK(avg.blocks() == 2);
    const FieldsData f = avg.finish();
    CHECK(f.at("omega_over_Omega", 2, 5) ==
          Approx(1.0 / 3.0).margin(1e-12)); // mass-weighted over samples
    CHECK(f.at("omega_over_Omega_stderr", 2, 5) == Approx(0.2).margin(1e-12));
    CHECK(f.at("samples", 2, 5) == Approx(3).epsilon(1e-12));
  }
}

TEST_CASE(
  "averaging: Gaussian kernel and the box in (x, z) conserve mass and momentum",
  "[averaging][gaussian]")
{
  Scene scene            = cell();
  scene.averaging.kernel = AveragingKernel::gaussian;
  scene.averaging.width  = 1e-3;
  scene.averaging.dr     = scene.averaging.dz =
    0.5e-3; // grid finer than w: the sums below are integrals
  const double    Omega = 2 * pi * scene.drive.rotation_rate;
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(0, 1);
  // A packing-like cloud: centres at least a radius from every wall.
  Cloud        c;
  double       mass = 0;
  const double ri   = scene.geometry.inner_radius,
               ro   = scene.geometry.outer_radius;
  for (int k = 0; k < 4000; ++k)
    {
      const double a = 0.78e-3 + u(rng) * 0.78e-3;
      const double r =
        std::sqrt((ri + a) * (ri + a) +
                  u(rng) * ((ro - a) * (ro - a) - (ri + a) * (ri + a)));
      c.add(r, u(rng) * pi / 6, a + u(rng) * (0.02 - a), a, Omega);
      mass += sphere_mass(a, scene.particles.density);
    }
  averaging::Averager avg(scene);
  avg.add(c.sample());
  const FieldsData f        = avg.finish();
  double           integral = 0, momentum = 0;
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir)
      {
        const double rho = f.at("density", iz, ir);
        integral += rho * avg.cell_volume(ir);
        if (rho > 0)
          momentum += rho * f.at("omega", iz, ir) * avg.cell_volume(ir);
      }
  INFO("Gaussian w = 1 mm on a 0.5 mm grid: mass integral / mass = "
       << integral / mass);
  CHECK(integral ==
        Approx(mass).epsilon(
          0.01)); // the 1 %; the kernel is normalised inside the walls
  CHECK(momentum == Approx(mass * Omega).epsilon(0.01));
  for (std::size_t b = 0; b < f.fields.at("omega").size(); ++b)
    if (f.fields.at("density")[b] >
        1e-6 * scene.particles.density) // where there is matter
      REQUIRE(f.fields.at("omega_over_Omega")[b] == Approx(1.0).margin(1e-9));

  SECTION(
    "box: periodic in x, averaged over y; v_y = c z gives d2 = c/2 exactly")
  {
    Scene box;
    box.geometry.type        = GeometryType::box;
    box.geometry.box_lx      = 0.02;
    box.geometry.box_ly      = 0.01;
    box.geometry.fill_height = 0.01;
    box.averaging.dr         = 0.002;
    box.averaging.dz         = 0.002;
    const double shear       = 4.0; // 1/s
    for (AveragingKernel kernel :
         {AveragingKernel::bins, AveragingKernel::gaussian})
      {
        box.averaging.kernel = kernel;
        box.averaging.width =
          2e-3; // the grid spacing: the sums over the grid are integrals
        averaging::Averager b(box);
        Cloud               k;
        double              m = 0;
        for (int i = 0; i < 3000; ++i)
          {
            const double a = 0.5e-3;
            k.x.push_back(u(rng) * 0.02);
            k.y.push_back(u(rng) * 0.01);
            k.z.push_back(a + u(rng) * 0.009);
            k.vx.push_back(0);
            k.vz.push_back(0);
            k.vy.push_back(shear * k.z.back());
            k.a.push_back(a);
            m += sphere_mass(a, box.particles.density);
          }
        b.add(k.sample());
        const FieldsData g = b.finish();
        CHECK(g.coordinates == "xz");
        CHECK(g.fields.count("v_y") == 1);
        CHECK(g.fields.count("omega") == 0);
        double total = 0;
        for (std::size_t iz = 0; iz < g.n_z(); ++iz)
          for (std::size_t ix = 0; ix < g.n_r(); ++ix)
            total += g.at("density", iz, ix) * b.cell_volume(ix);
        CHECK(total == Approx(m).epsilon(
                         kernel == AveragingKernel::bins ? 1e-12 : 0.01));
        if (kernel ==
            AveragingKernel::bins) // a bin's mean of v_y = c z is c times its
                                   // mean z: check d2 in the bulk
          for (std::size_t iz = 1; iz + 1 < 5; ++iz)
            for (std::size_t ix = 0; ix < g.n_r(); ++ix)
              CHECK(g.at("d2", iz, ix) == Approx(0.5 * shear).epsilon(0.15));
      }
  }
}

TEST_CASE("averaging: stress eigenvectors and co-axiality with the strain rate",
          "[averaging][coaxial]")
{
  // omega = c z (d1 = 0, d2 = r c / 2) and, in every bin, a stress p I + s_phiz
  // made by short contact segments at the bin centre; compression positive.
  // The non-co-axial variant adds sigma_rz in two blocks, -s/2 and -3s/2: mean
  // -s, standard error of the block means |(-s/2) - (-3s/2)| / 2 = s/2.
  Scene scene                    = cell();
  scene.averaging.block_interval = 0.25;
  const double c = 2.0, p = 50.0, s = 10.0, L = 1e-5;
  for (int variant = 0; variant < 2; ++variant)
    {
      averaging::Averager avg(scene);
      Cloud               cloud =
        at_bin_centres(avg, [&](double, double z) { return c * z; });
      auto contacts_with = [&](double s_off) {
        std::vector<averaging::ContactSegment> contacts;
        for (std::size_t k = 0; k < cloud.x.size(); ++k)
          {
            const double      r = std::hypot(cloud.x[k], cloud.y[k]);
            const std::size_t ir =
              std::size_t((r - scene.geometry.inner_radius) /
                          (avg.r_centres()[1] - avg.r_centres()[0]));
            const double V       = avg.cell_volume(ir);
            const double er[3]   = {cloud.x[k] / r, cloud.y[k] / r, 0},
                         ephi[3] = {-er[1], er[0], 0}, ez[3] = {0, 0, 1};
            const double *axes[3] = {er, ephi, ez};
            auto          segment =
              [&](const double *l_dir, const double *f_dir, double f) {
                averaging::ContactSegment seg{};
                for (int q = 0; q < 3; ++q)
                  {
                    seg.start[q] = (q == 0 ? cloud.x[k] :
                                    q == 1 ? cloud.y[k] :
                                             cloud.z[k]) -
                                   0.5 * L * l_dir[q];
                    seg.branch[q] = L * l_dir[q];
                    seg.force[q]  = f * f_dir[q];
                  }
                contacts.push_back(seg);
              };
            for (const double *e : axes)
              segment(e, e, -p * V / L); // -f l / V = p e e
            // Off-diagonal -1/2 (f_a l_b + f_b l_a) / V = -s on (phi, z)
            // (co-axial) or (r, z) (not).
            segment(ez, variant == 0 ? ephi : er, 2 * s_off * V / L);
          }
        return contacts;
      };
      if (variant == 0)
        {
          avg.add(cloud.sample(), contacts_with(s), 0.0);
        }
      else
        {
          avg.add(cloud.sample(), contacts_with(0.5 * s), 0.0);
          avg.add(cloud.sample(), contacts_with(1.5 * s), 0.3);
        }
      const FieldsData  f  = avg.finish();
      const std::size_t iz = 3, ir = 10;
      CHECK(f.at("pressure", iz, ir) == Approx(p).epsilon(1e-9));
      if (variant == 0)
        {
          CHECK(f.at("sigma_phiz", iz, ir) == Approx(-s).epsilon(1e-6));
          CHECK(f.at("coaxiality", iz, ir) == Approx(1).margin(1e-6));
          CHECK(f.at("principal_misalignment", iz, ir) ==
                Approx(0).margin(1e-3)); // degrees
          CHECK(f.at("neutral_misalignment", iz, ir) == Approx(0).margin(1e-3));
          CHECK(f.at("sigma_max", iz, ir) == Approx(p + s).epsilon(1e-6));
          CHECK(f.at("anisotropy", iz, ir) ==
                Approx(s / p).epsilon(1e-6)); // sqrt(J2) = s
          CHECK(f.at("mu", iz, ir) == Approx(s / p).epsilon(1e-6));
          // Major direction (0, -1, 1)/sqrt 2, sign fixed by its largest
          // component.
          CHECK(std::abs(f.at("e_max_phi", iz, ir)) ==
                Approx(std::sqrt(0.5)).epsilon(1e-6));
          CHECK(std::abs(f.at("e_max_z", iz, ir)) ==
                Approx(std::sqrt(0.5)).epsilon(1e-6));
          CHECK(f.at("e_max_r", iz, ir) == Approx(0).margin(1e-6));
        }
      else
        {
          CHECK(f.at("sigma_rz", iz, ir) == Approx(-s).epsilon(1e-6));
          CHECK(f.at("sigma_rz_stderr", iz, ir) ==
                Approx(0.5 * s).epsilon(1e-6));
          CHECK(f.at("coaxiality", iz, ir) ==
                Approx(0).margin(1e-6)); // dev sigma : D = 0
          CHECK(f.at("neutral_misalignment", iz, ir) ==
                Approx(90).margin(1e-3));
          CHECK(f.at("mu", iz, ir) ==
                Approx(0).margin(1e-6)); // |tau| counts only s_rphi and s_phiz
        }
    }
}

TEST_CASE(
  "averaging: a static column of touching spheres carries its weight (Eq. 2)",
  "[averaging][stress]")
{
  // N spheres stacked on the bottom at r = 5 cm: contact k (between spheres k
  // and k+1 from the bottom) carries the weight of the N - k spheres above it.
  const Scene         scene = cell();
  averaging::Averager avg(scene);
  const int           N = 8;
  const double a = 1e-3, g = 9.81, m = sphere_mass(a, scene.particles.density),
               r0 = 0.05, phi = 0.2;
  Cloud                                  c;
  std::vector<averaging::ContactSegment> contacts;
  for (int k = 0; k < N; ++k)
    {
      c.add(r0, phi, a + 2 * a * k, a, 0);
      if (k + 1 <
          N) // force on sphere k from k+1 (downward), branch up to k+1's centre
        contacts.push_back({{c.x[k], c.y[k], c.z[k]},
                            {0, 0, 2 * a},
                            {0, 0, -(N - 1 - k) * m * g}});
    }
  contacts.push_back({{c.x[0], c.y[0], c.z[0]},
                      {0, 0, -a},
                      {0, 0, N * m * g}}); // the bottom wall, half-branch
  // Contacts per sphere: the bottom one touches the wall and one sphere, the
  // top one a single sphere, the others two.
  std::vector<double> per_sphere(N, 2.0);
  per_sphere[N - 1] = 1;
  std::vector<double> fabric(6 * N,
                             0.0); // n (x) n of vertical contacts: zz only
  for (int k = 0; k < N; ++k)
    fabric[6 * k + 5] = per_sphere[k];
  auto sample     = c.sample();
  sample.contacts = per_sphere.data();
  sample.fabric   = fabric.data();
  avg.add(sample, contacts);
  const FieldsData f              = avg.finish();
  double           contacts_total = 0, spheres = 0;
  for (std::size_t b = 0; b < f.fields.at("coordination").size(); ++b)
    if (std::isfinite(f.fields.at("coordination")[b]))
      {
        contacts_total +=
          f.fields.at("coordination")[b] * f.fields.at("samples")[b];
        spheres += f.fields.at("samples")[b];
      }
  CHECK(spheres == N);
  CHECK(contacts_total == 2 * N - 1);
  double integral = 0, rz_part = 0;
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir)
      {
        const double szz = f.at("sigma_zz", iz, ir);
        if (std::isfinite(szz))
          integral += szz * avg.cell_volume(ir);
        const double srz = f.at("sigma_rz", iz, ir);
        if (std::isfinite(srz))
          rz_part += std::abs(srz);
      }
  // sum over contacts of f_z l_z = m g (2a N(N-1)/2 + a N): what the stress
  // integral must hold.
  const double expected = m * g * (2 * a * N * (N - 1) / 2.0 + a * N);
  CHECK(integral == Approx(expected).epsilon(1e-12));
  CHECK(rz_part ==
        Approx(0).margin(1e-15)); // a vertical column has no r-z shear
  // Fabric: the volume integral of F_zz = sum over spheres of V_p times its
  // contacts.
  double fabric_zz = 0, fabric_rr = 0;
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir)
      if (std::isfinite(f.at("fabric_zz", iz, ir)))
        {
          fabric_zz += f.at("fabric_zz", iz, ir) * avg.cell_volume(ir);
          fabric_rr += std::abs(f.at("fabric_rr", iz, ir));
        }
  CHECK(fabric_zz ==
        Approx(4.0 / 3.0 * pi * a * a * a * (2 * N - 1)).epsilon(1e-12));
  CHECK(fabric_rr == 0);
  // In the bin of the lowest sphere the stress is compressive (positive).
  const std::size_t ir = std::size_t((r0 - 0.0147) / (f.r[1] - f.r[0]));
  CHECK(f.at("sigma_zz", 0, ir) > 0);
  CHECK(f.at("pressure", 0, ir) > 0);
  CHECK(f.at("sigma_max", 0, ir) ==
        Approx(f.at("sigma_zz", 0, ir)).epsilon(1e-9));
}

TEST_CASE("averaging: a contact's stress in the local frame of its position",
          "[averaging][stress]")
{
  // A short oblique branch at phi0: every sub-point's frame is within 4e-5
  // rad of phi0's, so the bins' integral of sigma is -sym(f (x) l) rotated
  // into (e_r, e_phi, e_z) at phi0 to that relative accuracy; the trace does
  // not depend on the frame and is exact.
  const Scene         scene = cell();
  averaging::Averager avg(scene);
  const double        r0 = 0.05, phi0 = 0.3, z0 = 0.01, len = 2e-6;
  Cloud               c;
  c.add(r0, phi0, z0, 1e-3, 0);
  const double dir[3] = {0.6, -0.48, 0.64}; // a unit vector
  const double l[3]   = {len * dir[0], len * dir[1], len * dir[2]};
  const double f[3]   = {1.0, -2.0, 0.5};
  avg.add(c.sample(),
          {{{c.x[0], c.y[0], c.z[0]}, {l[0], l[1], l[2]}, {f[0], f[1], f[2]}}});
  const FieldsData F           = avg.finish();
  const double     e[3][3]     = {{std::cos(phi0), std::sin(phi0), 0},
                                  {-std::sin(phi0), std::cos(phi0), 0},
                                  {0, 0, 1}};
  const char      *names[3][3] = {{"sigma_rr", "sigma_rphi", "sigma_rz"},
                                  {"sigma_rphi", "sigma_phiphi", "sigma_phiz"},
                                  {"sigma_rz", "sigma_phiz", "sigma_zz"}};
  const double scale = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]) * len;
  double       trace = 0;
  for (int a = 0; a < 3; ++a)
    for (int b = a; b < 3; ++b)
      {
        double integral = 0;
        for (std::size_t iz = 0; iz < F.n_z(); ++iz)
          for (std::size_t ir = 0; ir < F.n_r(); ++ir)
            {
              const double s = F.at(names[a][b], iz, ir);
              if (std::isfinite(s))
                integral += s * avg.cell_volume(ir);
            }
        double fa = 0, fb = 0, la = 0, lb = 0;
        for (int q = 0; q < 3; ++q)
          {
            fa += e[a][q] * f[q];
            fb += e[b][q] * f[q];
            la += e[a][q] * l[q];
            lb += e[b][q] * l[q];
          }
        const double expected = -0.5 * (fa * lb + fb * la);
        INFO(names[a][b] << ": " << integral << " against " << expected);
        CHECK(integral == Approx(expected).margin(1e-4 * scale));
        if (a == b)
          trace += integral;
      }
  CHECK(trace ==
        Approx(-(f[0] * l[0] + f[1] * l[1] + f[2] * l[2])).epsilon(1e-12));
}

TEST_CASE("averaging: averagers of one grid share a frame's deposit",
          "[averaging]")
{
  // The fields and the time windows: one frame added to both at once gives
  // what two separate adds give, bit for bit.
  Scene scene                      = cell();
  scene.averaging.block_interval   = 0.5;
  Scene windows                    = scene;
  windows.averaging.start_time     = 0;
  windows.averaging.block_interval = 0.1;
  Frame                                  fr;
  std::mt19937_64                        rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 200; ++i)
    {
      const double r = 0.02 + 0.08 * u(rng), phi = 0.5 * u(rng);
      fr.id.push_back(i);
      fr.motion.push_back(i % 17 == 0); // some glued
      fr.radius.push_back(1e-3);
      for (double v : {r * std::cos(phi), r * std::sin(phi), 0.02 * u(rng)})
        fr.position.push_back(v);
      for (int q = 0; q < 3; ++q)
        fr.velocity.push_back(u(rng) - 0.5);
    }
  for (int k = 0; k + 1 < 200; k += 2)
    {
      fr.pair.push_back(k);
      fr.pair.push_back(k % 10 == 0 ? -1 : k + 1);
      for (int q = 0; q < 3; ++q)
        {
          fr.force.push_back(u(rng) - 0.5);
          fr.branch.push_back(1e-3 * (u(rng) - 0.5));
        }
    }
  averaging::Averager together_f(scene), together_w(windows), apart_f(scene),
    apart_w(windows);
  REQUIRE(together_f.same_grid(together_w));
  // What the deposit depends on tells two grids apart.
  Scene finer = scene, gauss = scene;
  finer.averaging.dz *= 0.5;
  gauss.averaging.kernel = AveragingKernel::gaussian;
  gauss.averaging.width  = 1e-3;
  CHECK_FALSE(together_f.same_grid(averaging::Averager(finer)));
  CHECK_FALSE(together_f.same_grid(averaging::Averager(gauss)));
  for (double t : {20.0, 20.3, 20.6})
    {
      fr.time = t;
      averaging::add_frame({&together_f, &together_w}, fr, "test");
      averaging::add_frame(apart_f, fr, "test");
      averaging::add_frame(apart_w, fr, "test");
    }
  const FieldsData a = together_f.finish(), b = apart_f.finish();
  FieldsData       wa, wb;
  together_w.add_windows(wa);
  apart_w.add_windows(wb);
  std::size_t compared = 0;
  for (const auto &[x, y] :
       {std::pair<const FieldsData *, const FieldsData *>{&a, &b}, {&wa, &wb}})
    for (const auto &[name, values] : x->fields)
      {
        REQUIRE(y->fields.count(name) == 1);
        const auto &other = y->fields.at(name);
        REQUIRE(values.size() == other.size());
        for (std::size_t k = 0; k < values.size(); ++k)
          if (!(std::isnan(values[k]) && std::isnan(other[k])))
            {
              INFO(name << "[" << k << "]");
              REQUIRE(values[k] == other[k]);
              ++compared;
            }
      }
  CHECK(compared > 1000);
}

TEST_CASE("averaging: a radial branch across ring columns, column by column",
          "[averaging][stress]")
{
  // Along a radial line the local frame does not turn: each of the 16
  // sub-points carries 1/16 of -f_r l_r into the column it lies in, and the
  // column's integral of sigma_rr is that share times the sub-points in it.
  const Scene         scene = cell();
  averaging::Averager avg(scene);
  const double        phi0 = 0.2, z0 = 0.01, r0 = 0.0401, len = 0.0077;
  Cloud               c;
  c.add(r0, phi0, z0, 1e-3, 0);
  for (double r : avg.r_centres()) // resting, so that every column has mass
    c.add(r, phi0, z0, 1e-3, 0);
  const double ex = std::cos(phi0), ey = std::sin(phi0);
  const double fr = -3.0, fz = 0.4; // force: radial and vertical parts
  avg.add(c.sample(),
          {{{c.x[0], c.y[0], c.z[0]},
            {len * ex, len * ey, 0},
            {fr * ex, fr * ey, fz}}});
  const FieldsData F  = avg.finish();
  const double     dr = F.r[1] - F.r[0], r_lo = F.r[0] - 0.5 * dr;
  std::vector<int> points(F.n_r(), 0);
  for (int k = 0; k < 16; ++k)
    ++points[std::size_t((r0 + (k + 0.5) / 16 * len - r_lo) / dr)];
  const std::size_t iz      = std::size_t(z0 / scene.averaging.dz);
  int               columns = 0;
  for (std::size_t ir = 0; ir < F.n_r(); ++ir)
    {
      const double srr = F.at("sigma_rr", iz, ir),
                   srz = F.at("sigma_rz", iz, ir);
      const double v   = avg.cell_volume(ir);
      const double rr  = std::isfinite(srr) ? srr * v : 0,
                   rz  = std::isfinite(srz) ? srz * v : 0;
      INFO("column " << ir << ": " << points[ir] << " sub-points");
      CHECK(rr == Approx(-points[ir] / 16.0 * fr * len).margin(1e-15));
      CHECK(rz == Approx(-0.5 * points[ir] / 16.0 * fz * len).margin(1e-15));
      columns += points[ir] > 0;
    }
  CHECK(columns >= 3);
}
