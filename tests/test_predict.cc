// The continuum prediction as files: prediction.h5 on the averaging grid,
// pressure from a DEM fields.h5, and shearband predict on the command line.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <vector>

#include "app/cli.h"
#include "calibration/laws.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "continuum/continuum.h"
#include "continuum_fixtures.h"

using namespace shearband;
using namespace shearband::continuum;
namespace
{

  Scene
  small_scene(double H)
  {
    Scene s;
    s.name                   = "small";
    s.geometry.type          = GeometryType::split_bottom;
    s.geometry.fill_height   = H;
    s.drive.rotation_rate    = 0.02;
    s.continuum.degree       = 2;
    s.continuum.refinements  = 3;
    s.continuum.pressure     = PressureModel::lithostatic;
    s.continuum.bulk_density = 1200;
    return s;
  }

  // The fitted band at the highest bin centre below the fill height.
  std::pair<double, double>
  surface_band(const FieldsData &f)
  {
    for (std::size_t k = f.band_z.size(); k-- > 0;)
      if (std::isfinite(f.band_R_c[k]))
        return {f.band_R_c[k], f.band_W[k]};
    return {NAN, NAN};
  }

} // namespace

TEST_CASE(
  "continuum: predict writes prediction.h5 on the averaging grid; the surface band moves inward with H",
  "[continuum]")
{
  const std::string   dir = "test_continuum_predict";
  std::vector<double> centres;
  for (const double H : {0.012, 0.024, 0.036})
    {
      const Scene scene = small_scene(H);
      SolveReport rep;
      predict(scene, test::seed_law(), dir, &rep);
      const FieldsData    f = read_fields(dir + "/prediction.h5");
      std::vector<double> r, z;
      shearband::averaging_grid(scene, r, z);
      REQUIRE(f.r == r);
      REQUIRE(f.z == z);
      CHECK(f.geometry == "split_bottom");
      CHECK(f.H == H);
      for (const char *name : {"omega",
                               "omega_over_Omega",
                               "v_phi",
                               "strain_rate",
                               "pressure",
                               "mu"})
        REQUIRE(f.fields.count(name));
      std::size_t inside = 0, outside = 0;
      for (std::size_t iz = 0; iz < f.n_z(); ++iz)
        for (std::size_t ir = 0; ir < f.n_r(); ++ir)
          {
            const double w = f.at("omega_over_Omega", iz, ir);
            if (f.z[iz] > H)
              {
                outside += std::isnan(w);
                continue;
              }
            ++inside;
            // the maximum principle of the convex problem: 0 <= omega <= Omega
            // (to roundoff)
            CHECK(w > -1e-9);
            CHECK(w < 1 + 1e-9);
            CHECK(f.at("v_phi", iz, ir) ==
                  Approx(f.r[ir] * f.at("omega", iz, ir)).epsilon(1e-12));
            CHECK(f.at("pressure", iz, ir) ==
                  Approx(1200 * 9.81 * (H - f.z[iz])).epsilon(1e-12));
          }
      CHECK(outside == (f.n_z() - inside / f.n_r()) * f.n_r()); // NaN above H
      const auto [R_c, W] = surface_band(f);
      std::cout << "predict H = " << H << " (H/R_s = " << H / 0.085
                << "): surface R_c = " << R_c << " m, W = " << W
                << " m; (R_s - R_c)/R_s = " << (0.085 - R_c) / 0.085
                << " (Fenistein (H/R_s)^2.5 = " << std::pow(H / 0.085, 2.5)
                << "); newton " << rep.newton_iterations << ", "
                << rep.wall_seconds << " s\n";
      REQUIRE(std::isfinite(R_c));
      CHECK(R_c < 0.085);
      CHECK(R_c > 0.0147);
      centres.push_back(R_c);
    }
  // inward, by more than a millimetre per step
  CHECK(centres[1] < centres[0] - 1e-3);
  CHECK(centres[2] < centres[1] - 1e-3);
  std::filesystem::remove_all(dir);
}

TEST_CASE(
  "continuum: pressure = dem from a fields.h5 (bilinear between bin centres)",
  "[continuum]")
{
  const std::string dir = "test_continuum_dem_pressure";
  std::filesystem::create_directories(dir);
  Scene scene = small_scene(0.024);
  // A fields.h5 with a lithostatic p at its bin centres, NaN above the surface
  // (no material).
  FieldsData fields;
  shearband::averaging_grid(scene, fields.r, fields.z);
  fields.R_i = scene.geometry.inner_radius;
  fields.R_s = scene.geometry.split_radius;
  fields.R_o = scene.geometry.outer_radius;
  fields.H   = scene.geometry.fill_height;
  fields.add("pressure");
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r(); ++ir)
      if (fields.z[iz] < fields.H)
        fields.at("pressure", iz, ir) = 1200 * 9.81 * (fields.H - fields.z[iz]);
  write_fields(dir + "/fields.h5", fields);

  const FieldsData lithostatic = predict(scene, test::seed_law(), dir);
  scene.continuum.pressure     = PressureModel::dem;
  SolveReport      rep;
  const FieldsData dem = predict(scene, test::seed_law(), dir, &rep);
  REQUIRE(rep.converged);
  // At the bin centres the interpolant is the data itself.
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r(); ++ir)
      if (fields.z[iz] < fields.H)
        CHECK(dem.at("pressure", iz, ir) ==
              Approx(fields.at("pressure", iz, ir)).epsilon(1e-12));
  // Between the top centre and the surface the DEM p is held at its top value,
  // below the lowest centre at its lowest: the band moves by less than 0.5 mm.
  const auto a = surface_band(lithostatic), b = surface_band(dem);
  std::cout << "dem pressure: surface R_c " << b.first << " m (lithostatic "
            << a.first << "), W " << b.second << " m (" << a.second << ")\n";
  CHECK(std::abs(a.first - b.first) < 5e-4);
  CHECK(std::abs(a.second - b.second) < 5e-4);

  // Lithostatic with continuum/bulk density = 0: rho_b from the DEM density
  // below 0.8 H.
  fields.add("density");
  for (std::size_t iz = 0; iz < fields.n_z(); ++iz)
    for (std::size_t ir = 0; ir < fields.n_r(); ++ir)
      if (fields.z[iz] < fields.H)
        fields.at("density", iz, ir) =
          fields.z[iz] < 0.8 * fields.H ? 1300.0 : 900.0;
  write_fields(dir + "/fields.h5", fields);
  scene.continuum.pressure      = PressureModel::lithostatic;
  scene.continuum.bulk_density  = 0;
  const ProblemData from_fields = problem_data(scene, dir);
  CHECK(from_fields.pressure(0.05, 0.004) ==
        Approx(1300 * 9.81 * 0.02).epsilon(1e-12));
  CHECK_THAT(from_fields.pressure_description,
             Catch::Contains("mean DEM density"));
  CHECK(problem_data(scene, dir + "/nothing").pressure(0.05, 0.004) ==
        Approx(0.6 * scene.particles.density * 9.81 * 0.02).epsilon(1e-12));

  scene.continuum.pressure      = PressureModel::dem;
  scene.continuum.pressure_file = dir + "/none.h5";
  CHECK_THROWS_WITH(problem_data(scene, dir),
                    Catch::Contains("entry 'continuum/pressure file'"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("continuum: shearband predict on the command line",
          "[continuum][cli]")
{
  const std::string dir = "test_continuum_cli";
  std::filesystem::create_directories(dir);
  {
    std::ofstream scene(dir + "/s.prm");
    scene
      << "subsection geometry\n set fill height = 0.024\nend\nsubsection continuum\n set refinements = 2\nend\n";
    std::ofstream law(dir + "/law.json");
    law
      << R"({"model": "power_law", "parameters": {"mu_ref": 0.4, "gamma_dot_ref": 1.0, "n": 0.3}})";
  }
  std::ostringstream out, err;
  const int          status = cli::run(
    {"predict", dir + "/s.prm", "--law", dir + "/law.json", "-o", dir + "/out"},
    out,
    err);
  INFO(out.str() << err.str());
  REQUIRE(status == 0);
  CHECK_THAT(out.str(),
             Catch::Contains("shearband predict: power_law, lithostatic"));
  CHECK_THAT(out.str(), Catch::Contains("R_c = "));
  const FieldsData f = read_fields(dir + "/out/prediction.h5");
  CHECK(f.source.find("shearband predict") == 0);
  CHECK(f.fields.count("omega_over_Omega"));
  CHECK(std::filesystem::exists(dir + "/out/prediction.pvd"));
  CHECK(std::filesystem::exists(dir + "/out/prediction.vtu"));
  // continuum/pressure = dem without a fields.h5: exit 2, and nothing written
  std::ostringstream out2, err2;
  CHECK(cli::run({"predict",
                  dir + "/s.prm",
                  "--law",
                  dir + "/law.json",
                  "-o",
                  dir + "/dem",
                  "--set",
                  "continuum/pressure=dem"},
                 out2,
                 err2) == 2);
  CHECK_THAT(err2.str(), Catch::Contains("continuum/pressure file"));
  CHECK_FALSE(std::filesystem::exists(dir + "/dem"));
  // the nonlocal model: solved, the coupled stage in the reported path, g in
  // prediction.h5
  {
    std::ofstream law(dir + "/nonlocal.json");
    law
      << R"({"model": "nonlocal_fluidity", "parameters": {"mu_s": 0.3819, "b": 0.9377, "A": 0.48, "d": 0.0022, "rho_p": 2000}})";
  }
  std::ostringstream out3, err3;
  // 3 refinements (h = 3 mm, xi ~ 2.4 mm): on the 2-refinement mesh (h = 6 mm)
  // Newton stalls (measured)
  const int status3 = cli::run({"predict",
                                dir + "/s.prm",
                                "--law",
                                dir + "/nonlocal.json",
                                "-o",
                                dir + "/nl",
                                "--set",
                                "continuum/refinements=3"},
                               out3,
                               err3);
  INFO(out3.str() << err3.str());
  std::cout << out3.str();
  REQUIRE(status3 == 0);
  CHECK_THAT(out3.str(), Catch::Contains("nonlocal newton"));
  const FieldsData nl = read_fields(dir + "/nl/prediction.h5");
  REQUIRE(nl.fields.count("fluidity"));
  for (std::size_t iz = 0; iz < nl.n_z(); ++iz)
    for (std::size_t ir = 0; ir < nl.n_r(); ++ir)
      if (nl.z[iz] < nl.H)
        CHECK(nl.at("fluidity", iz, ir) >
              0); // g = e^u > 0 by construction, finite
  CHECK(nl.numbers.at("nonlocal_iterations") > 0);
  std::filesystem::remove_all(dir);
}
