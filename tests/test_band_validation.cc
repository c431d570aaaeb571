// compare's band metrics (app/band_validation.h). The steadiness test of the
// DEM band on synthetic time windows: a band that moves is found moving by the
// amount it moved, a steady band with noise correlated over a block of windows
// gets drift z-scores of unit size (the window-by-window spread would
// underestimate its error), and the history follows the band. The mesh check: a
// width that changes with the mesh is marked as not converged.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "common/fields_file.h"
#include "common/scene.h"
#include "compare/band_validation.h"

using namespace shearband;

namespace
{

  constexpr double window = 0.1; // s
  // The default averaging/block interval: 0.25 s is 3 windows.
  const double  block_interval = Scene{}.averaging.block_interval;
  constexpr int n_windows      = 80; // 8 s of shear, averaged over 4-8 s

  // R_c(t) = R_c0 + rate * (t - 4 s), W = 12 mm; noise of amplitude `noise` per
  // bin, the same for `correlated` consecutive windows (counted from the
  // averaging start).
  FieldsData
  windows(double rate, double noise, int correlated, unsigned seed)
  {
    FieldsData f;
    for (int i = 0; i < 36; ++i)
      f.r.push_back(0.021 + 0.0025 * i);
    for (int k = 0; k < 9; ++k)
      f.z.push_back(0.002 + 0.004 * k);
    f.H = 0.036, f.d_mean = 0.0015, f.R_s = 0.085;
    f.numbers["averaging_start_time"] = 4.0;
    f.numbers["averaging_end_time"]   = 8.0;
    const std::size_t nb              = f.r.size() * f.z.size();
    auto             &w               = f.windows["omega_over_Omega"];
    w.assign(n_windows * nb, NAN);
    std::mt19937                     rng(seed);
    std::normal_distribution<double> gauss(0.0, noise);
    std::vector<double>              shared(nb);
    for (int iw = 0; iw < n_windows; ++iw)
      {
        const double t = (iw + 0.5) * window;
        f.window_time.push_back(t);
        if ((iw - 40) % correlated == 0 || iw < 40)
          for (auto &s : shared)
            s = gauss(rng);
        const double R_c = 0.075 + rate * (t - 4.0);
        for (std::size_t iz = 0; iz < f.z.size(); ++iz)
          for (std::size_t ir = 0; ir < f.r.size(); ++ir)
            {
              const std::size_t b = iz * f.r.size() + ir;
              w[iw * nb + b] =
                0.5 + 0.5 * std::erf((f.r[ir] - R_c) / 0.012) + shared[b];
            }
      }
    return f;
  }

} // namespace

TEST_CASE(
  "a band that moves through the averaging interval is not steady, and its drift is measured",
  "[compare][steadiness]")
{
  // 1 mm/s: the halves' centres are 2 s apart, a drift of 2 mm = 1.33 d.
  const auto s =
    pipeline::steadiness_json(windows(1e-3, 0.02, 1, 1), block_interval);
  REQUIRE(s.contains("steady"));
  CHECK_FALSE(s["steady"].get<bool>());
  CHECK(s["mean_R_c_drift_stderr_diameters"].get<double>() <
        0.15); // the trend inside each half adds to it
  CHECK_FALSE(s["drift_within_2_stderr"].get<bool>());
  CHECK(s["mean_R_c_drift_diameters"].get<double>() ==
        Approx(2e-3 / 1.5e-3).epsilon(0.05));
  CHECK(std::abs(s["mean_W_drift_percent"].get<double>()) < 2.0);
  CHECK(s["windows_per_block"].get<int>() == 3);
  // The history (chunks of 4 blocks = 1.2 s) follows R_c(t) from the shear
  // start.
  const auto &h = s["history"];
  REQUIRE(h["R_c_mean"].size() == h["time"].size());
  REQUIRE(h["time"].size() == 6);
  for (std::size_t c = 0; c < h["time"].size(); ++c)
    {
      const double t = h["time"][c].get<double>();
      CHECK(h["R_c_mean"][c].get<double>() ==
            Approx(0.075 + 1e-3 * (t - 4.0)).margin(1e-4));
      CHECK(h["W_mean"][c].get<double>() == Approx(0.012).margin(3e-4));
    }
}

TEST_CASE(
  "a steady band with noise correlated over a block has drift z-scores of unit size",
  "[compare][steadiness]")
{
  // |z| of a standard normal has mean sqrt(2/pi) = 0.80. With noise shared by
  // the 3 windows of a block, standard errors from the windows' spread would be
  // sqrt(3) too small (mean |z| 1.4).
  double    sum    = 0;
  int       steady = 0, inside = 0;
  const int seeds = 24;
  for (int seed = 0; seed < seeds; ++seed)
    {
      const auto s =
        pipeline::steadiness_json(windows(0.0, 0.03, 3, 100 + seed),
                                  block_interval);
      REQUIRE(s.contains("mean_abs_z_R_c"));
      sum += 0.5 * (s["mean_abs_z_R_c"].get<double>() +
                    s["mean_abs_z_W"].get<double>());
      steady += s["steady"].get<bool>();
      // The mean drift's own 2-sigma interval holds the true drift (0) about 95
      // % of the time.
      inside += std::abs(s["mean_R_c_drift_diameters"].get<double>()) <=
                2 * s["mean_R_c_drift_stderr_diameters"].get<double>();
    }
  const double mean_abs_z = sum / seeds;
  CHECK(mean_abs_z > 0.55);
  CHECK(mean_abs_z < 1.05);
  CHECK(
    steady ==
    seeds); // the drift bound (drift + 2 stderr) is far inside 0.5 d and 10 %
  CHECK(inside >= seeds * 3 / 4);
}

TEST_CASE("a drift too small for the validation targets leaves the band steady",
          "[compare][steadiness]")
{
  // 0.03 mm/s: 0.06 mm = 0.04 d between the halves' centres, against a bound of
  // 0.5 d.
  const auto slow =
    pipeline::steadiness_json(windows(3e-5, 0.02, 1, 7), block_interval);
  CHECK(slow["steady"].get<bool>());
  // 0.4 mm/s: 0.53 d, beyond the bound.
  const auto fast =
    pipeline::steadiness_json(windows(4e-4, 0.02, 1, 7), block_interval);
  CHECK_FALSE(fast["steady"].get<bool>());
  CHECK(fast["mean_R_c_drift_diameters"].get<double>() ==
        Approx(0.8e-3 / 1.5e-3).epsilon(0.1));
}

TEST_CASE("steadiness needs windows in the averaging interval",
          "[compare][steadiness]")
{
  FieldsData f = windows(0.0, 0.0, 1, 0);
  f.numbers["averaging_start_time"] =
    7.5; // 5 windows: fewer than 2 blocks per half
  CHECK(pipeline::steadiness_json(f, block_interval).contains("status"));
  f.windows.clear();
  CHECK(pipeline::steadiness_json(f, block_interval).contains("status"));
}

TEST_CASE("a band width that changes with the mesh is marked as not converged",
          "[compare][mesh]")
{
  FieldsData dem;
  dem.H = 0.036, dem.d_mean = 0.0015;
  auto bands = [](double w_scale) {
    FieldsData f;
    for (int k = 0; k < 9; ++k)
      {
        f.band_z.push_back(0.002 + 0.004 * k);
        f.band_R_c.push_back(0.075 + 0.0003 * w_scale);
        f.band_W.push_back(0.012 * w_scale);
      }
    return f;
  };
  const FieldsData fine = bands(1.0);
  // The rate-independent law's pattern: the width halves with each refinement.
  const auto halving = pipeline::mesh_check_json(dem, fine, bands(2.0));
  CHECK(halving["W_mesh_change_percent"].get<double>() == Approx(100.0));
  CHECK_FALSE(halving["W_mesh_converged"].get<bool>());
  const auto close = pipeline::mesh_check_json(dem, fine, bands(1.03));
  CHECK(close["W_mesh_change_percent"].get<double>() == Approx(3.0));
  CHECK(close["R_c_mesh_change_diameters"].get<double>() ==
        Approx(0.0003 * 0.03 / 0.0015));
  CHECK(close["W_mesh_converged"].get<bool>());
  FieldsData none = bands(1.0);
  for (auto &r : none.band_R_c)
    r = NAN;
  CHECK_FALSE(
    pipeline::mesh_check_json(dem, fine, none).contains("W_mesh_converged"));
}

TEST_CASE(
  "the validation targets: met, missed in R_c, missed because the width is mesh-set",
  "[compare][mesh]")
{
  nlohmann::json ok = {{"R_c_rms_diameters", 0.3},
                       {"W_rms_percent", 8.0},
                       {"W_mesh_converged", true}};
  pipeline::targets_verdict(ok);
  CHECK(ok["meets_targets"].get<bool>());
  nlohmann::json far = {{"R_c_rms_diameters", 1.41}, {"W_rms_percent", 22.8}};
  pipeline::targets_verdict(far);
  CHECK_FALSE(far["meets_targets"].get<bool>());
  CHECK(far["misses_targets_by"].get<std::string>() ==
        "R_c rms 1.41 d > 0.5 d; W rms 22.8 % > 10 %");
  nlohmann::json mesh = {{"R_c_rms_diameters", 0.2},
                         {"W_rms_percent", 3.0},
                         {"W_mesh_converged", false}};
  pipeline::targets_verdict(mesh);
  CHECK_FALSE(mesh["meets_targets"].get<bool>());
  CHECK(mesh["misses_targets_by"].get<std::string>() == "W is set by the mesh");
}

TEST_CASE(
  "the DEM cost curve: the scatter of the band over groups of m windows, and its wall time",
  "[compare][cost]")
{
  // No noise; R_c alternates 75 mm +- 1 mm from window to window. Groups of one
  // window scatter by 1 mm (sample standard deviation over the 40 windows of
  // the averaging interval); groups of two windows all hold the same mean
  // profile, so their bands agree exactly.
  FieldsData        f  = windows(0.0, 0.0, 1, 1);
  const std::size_t nb = f.r.size() * f.z.size();
  auto             &w  = f.windows["omega_over_Omega"];
  for (int iw = 0; iw < n_windows; ++iw)
    {
      const double R_c = 0.075 + (iw % 2 == 0 ? 1e-3 : -1e-3);
      for (std::size_t iz = 0; iz < f.z.size(); ++iz)
        for (std::size_t ir = 0; ir < f.r.size(); ++ir)
          w[iw * nb + iz * f.r.size() + ir] =
            0.5 + 0.5 * std::erf((f.r[ir] - R_c) / 0.012);
    }
  const nlohmann::json run = {{"mobile_particles", 1000},
                              {"particle_steps_per_second", 1e6},
                              {"time_step", 1e-5}};
  const auto           c   = pipeline::cost_curve_json(f, "test scene", run);
  CHECK(c["label"] == "test scene");
  CHECK(c["z"].get<double>() ==
        Approx(0.030)); // the highest bin centre <= H - 2 d
  const auto &rows = c["rows"];
  REQUIRE(rows.size() >= 5);
  CHECK(rows[0]["m"] == 1);
  CHECK(rows[0]["groups"] == 40);
  CHECK(rows[0]["fitted"] == 40);
  CHECK(rows[0]["sigma_R_c_d"].get<double>() ==
        Approx(1e-3 * std::sqrt(40.0 / 39.0) / 1.5e-3).epsilon(1e-6));
  CHECK(rows[0]["sigma_W_d"].get<double>() < 1e-6);
  // One window: 0.1 s = 1e4 steps of 1000 particles at 1e6 particle-steps/s, 10
  // s of wall time.
  CHECK(rows[0]["simulated_s"].get<double>() == Approx(0.1));
  CHECK(rows[0]["wall_s"].get<double>() == Approx(10.0));
  CHECK(rows[1]["m"] == 2);
  CHECK(rows[1]["groups"] == 20);
  CHECK(rows[1]["sigma_R_c_d"].get<double>() < 1e-9);
  std::size_t previous = 0;
  for (const auto &row : rows)
    { // each row a new number of groups, at least 2
      CHECK(row["groups"].get<std::size_t>() >= 2);
      CHECK(row["groups"].get<std::size_t>() != previous);
      previous = row["groups"].get<std::size_t>();
    }
  // Without windows the curve says why it is empty.
  FieldsData none = f;
  none.windows.clear();
  const auto empty = pipeline::cost_curve_json(none, "x", run);
  CHECK(empty["rows"].empty());
  CHECK(empty.contains("status"));
}

namespace
{
  // A packing of bulk density 1300 kg/m^3 filled to `surface` over a ring of
  // the seed's radii, binned as the averaging bins it (a bin holds its
  // volume's mean density, none above the surface), with a looser bottom row
  // (the glued bumps) and a dilated band at the split.
  FieldsData
  packing(double surface, double H)
  {
    FieldsData f;
    f.R_i = 0.0147, f.R_o = 0.110, f.R_s = 0.085, f.H = H, f.d_mean = 0.0022;
    const int    n_r = 17, n_z = 20;
    const double h = 0.0028, dr = (f.R_o - f.R_i) / n_r;
    for (int i = 0; i < n_r; ++i)
      f.r.push_back(f.R_i + (i + 0.5) * dr);
    for (int k = 0; k < n_z; ++k)
      f.z.push_back((k + 0.5) * h);
    auto &rho = f.fields["density"];
    rho.assign(n_r * n_z, NAN);
    for (int k = 0; k < n_z; ++k)
      for (int i = 0; i < n_r; ++i)
        {
          const double filled =
            std::clamp((surface - k * h) / h, 0.0, 1.0); // of the bin
          const double bulk = (k == 0 ? 0.75 : 1.0) *
                              (std::abs(f.r[i] - f.R_s) < 0.01 ? 0.96 : 1.0) *
                              1300.0;
          if (filled > 0)
            rho[k * n_r + i] = filled * bulk;
        }
    return f;
  }
} // namespace

TEST_CASE("the height the DEM's packing fills is measured from its density",
          "[compare]")
{
  // A flat surface inside a bin, at 36 mm nominal: found where it is.
  const auto at_36 = pipeline::fill_height_json(packing(0.03575, 0.036));
  REQUIRE(at_36["status"] == "ok");
  CHECK(at_36["measured_m"].get<double>() == Approx(0.03575).epsilon(1e-12));
  CHECK(at_36["matches"].get<bool>());
  // A packing that fills 44.5 mm of a 48 mm cell is not the continuum's cell.
  const auto short_fill = pipeline::fill_height_json(packing(0.0445, 0.048));
  CHECK(short_fill["measured_m"].get<double>() ==
        Approx(0.0445).epsilon(1e-12));
  CHECK(short_fill["difference_diameters"].get<double>() ==
        Approx((0.0445 - 0.048) / 0.0022).epsilon(1e-9));
  CHECK_FALSE(short_fill["matches"].get<bool>());
  // Half a diameter is the limit.
  CHECK(pipeline::fill_height_json(packing(0.048 - 0.0010, 0.048))["matches"]
          .get<bool>());
  CHECK_FALSE(
    pipeline::fill_height_json(packing(0.048 - 0.0012, 0.048))["matches"]
      .get<bool>());
  // No density, no figure.
  FieldsData none = packing(0.036, 0.036);
  none.fields.clear();
  CHECK(pipeline::fill_height_json(none)["status"].get<std::string>().rfind(
          "not measured", 0) == 0);
}

TEST_CASE("a surface bin filled to more than 90 % is still measured exactly",
          "[compare]")
{
  // 47.5 mm lies 96 % up its bin [44.8, 47.6] mm.
  const auto f = pipeline::fill_height_json(packing(0.0475, 0.048));
  CHECK(f["measured_m"].get<double>() == Approx(0.0475).epsilon(1e-12));
}
