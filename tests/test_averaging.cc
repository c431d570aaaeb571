// Toroidal-bin averaging (DESIGN.md §3): conservation and exact kinematics.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <random>

#include "common/contact_law.h"
#include "common/errors.h"
#include "dem/averaging.h"

using namespace shearband;

namespace {

Scene cell() {
  Scene s;
  s.geometry.type = GeometryType::split_bottom;
  s.geometry.sector_angle = 30;
  s.geometry.fill_height = 0.02;
  s.drive.rotation_rate = 0.01;
  return s;
}

struct Cloud {
  std::vector<double> x, y, z, vx, vy, vz, a;
  dem::ParticleSample sample() const { return {x.data(), y.data(), z.data(), vx.data(), vy.data(), vz.data(), a.data(), x.size()}; }
  // A particle at cylindrical (r, phi, z) turning with angular velocity w about z.
  void add(double r, double phi, double zz, double radius, double w) {
    x.push_back(r * std::cos(phi)); y.push_back(r * std::sin(phi)); z.push_back(zz);
    vx.push_back(-w * y.back()); vy.push_back(w * x.back()); vz.push_back(0);
    a.push_back(radius);
  }
};

// One particle at every bin centre, turning with omega(r, z).
template <class Omega>
Cloud at_bin_centres(const dem::BinAverager& avg, Omega omega) {
  Cloud c;
  for (double z : avg.z_centres())
    for (double r : avg.r_centres()) c.add(r, 0.2, z, 1e-3, omega(r, z));
  return c;
}

}  // namespace

TEST_CASE("averaging: mass, rigid rotation, linear shear, band, block errors", "[averaging]") {
  const Scene scene = cell();
  const double Omega = 2 * pi * scene.drive.rotation_rate;

  SECTION("the density field integrates to the particle mass") {
    dem::BinAverager avg(scene);
    Cloud c;
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> u(0, 1);
    double total = 0;
    for (int k = 0; k < 3000; ++k) {
      const double r = std::sqrt(0.0147 * 0.0147 + u(rng) * (0.11 * 0.11 - 0.0147 * 0.0147));
      const double a = 0.78e-3 + u(rng) * 0.78e-3;
      c.add(r, u(rng) * pi / 6, u(rng) * 0.02, a, 0.3 * u(rng));
      total += sphere_mass(a, scene.particles.density);
    }
    avg.add(c.sample());
    const FieldsData f = avg.finish();
    double integral = 0;
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir) integral += f.at("density", iz, ir) * avg.bin_volume(ir);
    CHECK(integral == Approx(total).epsilon(1e-12));
  }
  SECTION("rigid rotation: omega/Omega = 1 and no strain rate") {
    dem::BinAverager avg(scene);
    Cloud c;
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(0, 1);
    for (int k = 0; k < 3000; ++k) c.add(0.015 + 0.094 * u(rng), u(rng) * pi / 6, 0.02 * u(rng), 1e-3, Omega);
    avg.add(c.sample());
    const FieldsData f = avg.finish();
    int bins = 0;
    for (std::size_t b = 0; b < f.fields.at("omega").size(); ++b) {
      if (!std::isfinite(f.fields.at("omega")[b])) continue;
      ++bins;
      CHECK(f.fields.at("omega_over_Omega")[b] == Approx(1.0).margin(1e-12));
      const double rate = f.fields.at("strain_rate")[b];
      if (std::isfinite(rate)) CHECK(rate < 1e-12 * Omega);
    }
    CHECK(bins > 200);
    // Momentum: the mass-weighted omega field integrates to sum m omega of the particles.
    double field = 0, particles = 0;
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir) {
        const double rho = f.at("density", iz, ir), w = f.at("omega", iz, ir);
        if (rho > 0) field += rho * w * avg.bin_volume(ir);  // sum m omega, per bin
      }
    for (std::size_t k = 0; k < c.x.size(); ++k) particles += sphere_mass(c.a[k], scene.particles.density) * Omega;
    CHECK(field == Approx(particles).epsilon(1e-10));
  }
  SECTION("linear shear omega = c z: gamma_dot = r c / 2 and theta = 90 degrees, exactly") {
    dem::BinAverager avg(scene);
    const double c = 3.0;  // 1/(m s)
    avg.add(at_bin_centres(avg, [&](double, double z) { return c * z; }).sample());
    const FieldsData f = avg.finish();
    for (std::size_t iz = 0; iz < f.n_z(); ++iz)
      for (std::size_t ir = 0; ir < f.n_r(); ++ir) {
        CHECK(f.at("strain_rate", iz, ir) == Approx(0.5 * f.r[ir] * c).epsilon(1e-9));
        CHECK(f.at("d1", iz, ir) == Approx(0).margin(1e-12));
        CHECK(f.at("theta", iz, ir) == Approx(pi / 2).margin(1e-9));
      }
  }
  SECTION("an erf profile: the band fit at every height recovers R_c and W") {
    dem::BinAverager avg(scene);
    const double rc = 0.07, w = 0.012;
    avg.add(at_bin_centres(avg, [&](double r, double) { return Omega * (0.5 + 0.5 * std::erf((r - rc) / w)); }).sample());
    const FieldsData f = avg.finish();
    REQUIRE(f.band_z.size() == f.n_z());
    for (std::size_t iz = 0; iz < f.n_z(); ++iz) {
      CHECK(f.band_R_c[iz] == Approx(rc).margin(1e-8));
      CHECK(f.band_W[iz] == Approx(w).margin(1e-8));
    }
    // fields.h5 round trip: what is written is read back unchanged.
    const std::string path = (std::filesystem::temp_directory_path() / "shearband_test_fields.h5").string();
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
  SECTION("two snapshots: block standard error |a - b| / 2") {
    dem::BinAverager avg(scene);
    avg.add(at_bin_centres(avg, [&](double, double) { return 0.2 * Omega; }).sample());
    avg.add(at_bin_centres(avg, [&](double, double) { return 0.6 * Omega; }).sample());
    const FieldsData f = avg.finish();
    CHECK(f.at("omega_over_Omega", 2, 5) == Approx(0.4).margin(1e-12));
    CHECK(f.at("omega_over_Omega_stderr", 2, 5) == Approx(0.2).margin(1e-12));
    CHECK(f.at("samples", 2, 5) == 2);
  }
  SECTION("what is not built says so") {
    Scene box = scene;
    box.geometry.type = GeometryType::box;
    CHECK_THROWS_AS(dem::BinAverager(box), NotImplemented);
    Scene gauss = scene;
    gauss.averaging.kernel = AveragingKernel::gaussian;
    CHECK_THROWS_AS(dem::BinAverager(gauss), NotImplemented);
  }
}

TEST_CASE("averaging: a static column of touching spheres carries its weight (Eq. 2)", "[averaging][stress]") {
  // N spheres stacked on the bottom at r = 5 cm: contact k (between spheres k and
  // k+1 from the bottom) carries the weight of the N - k spheres above it.
  const Scene scene = cell();
  dem::BinAverager avg(scene);
  const int N = 8;
  const double a = 1e-3, g = 9.81, m = sphere_mass(a, scene.particles.density), r0 = 0.05, phi = 0.2;
  Cloud c;
  std::vector<dem::ContactSegment> contacts;
  for (int k = 0; k < N; ++k) {
    c.add(r0, phi, a + 2 * a * k, a, 0);
    if (k + 1 < N)  // force on sphere k from k+1 (downward), branch up to k+1's centre
      contacts.push_back({{c.x[k], c.y[k], c.z[k]}, {0, 0, 2 * a}, {0, 0, -(N - 1 - k) * m * g}});
  }
  contacts.push_back({{c.x[0], c.y[0], c.z[0]}, {0, 0, -a}, {0, 0, N * m * g}});  // the bottom wall, half-branch
  // Contacts per sphere: the bottom one touches the wall and one sphere, the top one
  // a single sphere, the others two.
  std::vector<double> per_sphere(N, 2.0);
  per_sphere[N - 1] = 1;
  auto sample = c.sample();
  sample.contacts = per_sphere.data();
  avg.add(sample, contacts);
  const FieldsData f = avg.finish();
  double contacts_total = 0, spheres = 0;
  for (std::size_t b = 0; b < f.fields.at("coordination").size(); ++b)
    if (std::isfinite(f.fields.at("coordination")[b])) {
      contacts_total += f.fields.at("coordination")[b] * f.fields.at("samples")[b];
      spheres += f.fields.at("samples")[b];
    }
  CHECK(spheres == N);
  CHECK(contacts_total == 2 * N - 1);
  double integral = 0, rz_part = 0;
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir) {
      const double szz = f.at("sigma_zz", iz, ir);
      if (std::isfinite(szz)) integral += szz * avg.bin_volume(ir);
      const double srz = f.at("sigma_rz", iz, ir);
      if (std::isfinite(srz)) rz_part += std::abs(srz);
    }
  // sum over contacts of f_z l_z = m g (2a N(N-1)/2 + a N): what the stress integral must hold.
  const double expected = m * g * (2 * a * N * (N - 1) / 2.0 + a * N);
  CHECK(integral == Approx(expected).epsilon(1e-12));
  CHECK(rz_part == Approx(0).margin(1e-15));  // a vertical column has no r-z shear
  // In the bin of the lowest sphere the stress is compressive (positive).
  const std::size_t ir = std::size_t((r0 - 0.0147) / (f.r[1] - f.r[0]));
  CHECK(f.at("sigma_zz", 0, ir) > 0);
  CHECK(f.at("pressure", 0, ir) > 0);
  CHECK(f.at("sigma_max", 0, ir) == Approx(f.at("sigma_zz", 0, ir)).epsilon(1e-9));
}
