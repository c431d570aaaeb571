// The nonlocal fluidity law (Henann & Kamrin): its calibration from a
// manufactured solution, on the quick scene's grid.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "calibration/calibrate.h"
#include "calibration/fit_models.h"
#include "calibration/fluidity.h"
#include "calibration/least_squares.h"
#include "calibration/synthetic.h"
#include "calibration_fixtures.h"

using namespace shearband;
using namespace shearband::calibration;
using namespace shearband::test;
namespace fs = std::filesystem;

namespace
{

  // Henann & Kamrin's glass beads on the quick scene's grid (38 x 16 bins, 2.5
  // mm x 2.7 mm, H = 36 mm): the band (width 12 mm) spans 5 bins, so the
  // 5-point Laplacian's truncation error stays small against the curvature.
  const law::NonlocalFluidity glass_beads{0.38, 0.9, 0.48, 0.0022, 2000};

  SyntheticOptions
  nonlocal_grid(double mu_noise, unsigned seed)
  {
    SyntheticOptions o;
    o.n_r      = 38;
    o.n_z      = 16;
    o.H        = 0.036;
    o.mu_noise = mu_noise;
    o.seed     = seed;
    return o;
  }

  FitResult
  fit_fluidity(const FieldsData &f, FluidityStencil &stencil)
  {
    const Selection sel    = select_bins(f, SelectionOptions{}, "synthetic");
    stencil                = fluidity_stencil(f, sel, 1e-6 * f.Omega);
    const ModelSpec   spec = fluidity_model(stencil.data);
    const std::size_t n    = stencil.data.size();
    return fit_least_squares(
      spec.problem(std::vector<double>(n, 0.0), std::vector<double>(n, 1.0)));
  }

} // namespace

TEST_CASE("calibration: nonlocal fluidity from a manufactured solution",
          "[calibration]")
{
  const auto  &truth         = glass_beads;
  const double true_theta[3] = {truth.mu_s, truth.b, truth.A};
  SECTION(
    "the manufactured mu solves the fluidity equation; the model's Jacobian")
  {
    // Band centre (lap g < 0), flank (lap g > 0, mu > mu_s) and creeping tail
    // (mu < mu_s).
    for (const auto &[g, lap, p] :
         std::vector<std::tuple<double, double, double>>{{2.0, -2e4, 300},
                                                         {0.5, 5e3, 300},
                                                         {0.1, 2e3, 100},
                                                         {0.12, 1.0, 500}})
      {
        const double mu = nonlocal_mu(truth, g, lap, p);
        const double xi = truth.xi(mu).value, g_loc = truth.g_loc(mu, p).value;
        INFO("g " << g << ", lap g " << lap << ", p " << p << ": mu " << mu);
        CHECK(xi * xi * lap ==
              Approx(g - g_loc).epsilon(1e-9).margin(1e-12 * g));
      }
    CHECK(nonlocal_mu(truth, 0.1, 2e3, 100) < truth.mu_s);
    CHECK(nonlocal_mu(truth, 2.0, -2e4, 300) > truth.mu_s);
    CHECK_THROWS_AS(nonlocal_mu(truth, 100.0, 0.0, 1.0),
                    std::invalid_argument); // g above every g_loc
    const FieldsData f =
      synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 1));
    const Selection       sel = select_bins(f, SelectionOptions{}, "synthetic");
    const FluidityStencil st  = fluidity_stencil(f, sel, 0);
    std::size_t           below = 0;
    for (double mu : st.data.mu)
      below += mu < truth.mu_s;
    CHECK(below > 20); // both branches of |mu - mu_s| are in the data
    CHECK(st.data.size() - below > 20);
    check_jacobian(fluidity_model(st.data),
                   Eigen::Vector3d(0.37, 1.1, 0.4),
                   st.data.size());
    std::vector<double> mu, w;
    check_jacobian(local_limit_model(fit_data(sel, f.d_mean, f.rho_p, mu, w)),
                   Eigen::Vector2d(0.3, 2.0),
                   50);
  }
  SECTION(
    "exact fields: mu_s, b, A to the truncation error of the finite-difference Laplacian")
  {
    FluidityStencil st;
    const FitResult r =
      fit_fluidity(synthetic_nonlocal_fields(truth, nonlocal_grid(0, 1)), st);
    INFO("mu_s " << r.theta[0] << ", b " << r.theta[1] << ", A " << r.theta[2]
                 << " from " << r.n << " bins");
    CHECK(r.n == st.data.size());
    CHECK(r.theta[0] == Approx(truth.mu_s).epsilon(2e-4));
    CHECK(r.theta[1] == Approx(truth.b).epsilon(0.03));
    CHECK(r.theta[2] == Approx(truth.A).epsilon(2e-3));
  }
  SECTION("noisy mu, 8 seeds: the truth inside the 95 % intervals")
  {
    int       covered[3] = {0, 0, 0};
    const int seeds      = 8;
    for (int s = 1; s <= seeds; ++s)
      {
        FluidityStencil st;
        const FitResult r = fit_fluidity(
          synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 10 + s)), st);
        for (int j = 0; j < 3; ++j)
          covered[j] +=
            r.lower[j] <= true_theta[j] && true_theta[j] <= r.upper[j];
        WARN("seed " << s << ": mu_s " << r.theta[0] << " +- " << r.stderr_[0]
                     << ", b " << r.theta[1] << " +- " << r.stderr_[1] << ", A "
                     << r.theta[2] << " +- " << r.stderr_[2]);
      }
    for (int j = 0; j < 3; ++j)
      {
        INFO(j << ": covered " << covered[j] << " of " << seeds);
        CHECK(covered[j] >= 6); // 95 %: P(X <= 5 | n = 8) = 0.6 %
      }
  }
  SECTION(
    "the errors-in-variables limit: noisy mu makes lap g noise, b runs up and A down")
  {
    // g = gamma_dot / mu carries the noise of mu, and the 5-point Laplacian
    // multiplies it by ~4.5 / h^2: at 2.6 % relative noise in mu (0.01) it
    // swamps the band's curvature. The fit then reads the noise as "no local
    // rheology" (b large) and "less cooperativity" (A small): the signature of
    // the quick scene's DEM fields (15 % relative noise).
    FluidityStencil st;
    const FitResult r =
      fit_fluidity(synthetic_nonlocal_fields(truth, nonlocal_grid(0.01, 1)),
                   st);
    WARN("mu noise 0.01: mu_s " << r.theta[0] << ", b " << r.theta[1] << ", A "
                                << r.theta[2]);
    CHECK(r.lower[1] > 10 * truth.b);
    CHECK(r.upper[2] < truth.A);
  }
  TempDir dir;
  SECTION(
    "fields.h5 -> law.json: --model nonlocal_fluidity; a candidate, not chosen by the held-out error")
  {
    const std::string path = dir / "nonlocal.h5";
    write_fields(path,
                 synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 3)));
    CliResult r = run_cli({"calibrate",
                           path,
                           "-o",
                           dir / "nonlocal.json",
                           "--model",
                           "nonlocal_fluidity"});
    INFO(r.err << r.out);
    REQUIRE(r.status == 0);
    const auto doc = read_json(dir / "nonlocal.json");
    CHECK(doc["model"] == "nonlocal_fluidity");
    const auto back = std::get<law::NonlocalFluidity>(
      law::read_law_file(dir / "nonlocal.json"));
    for (const auto &[name, value] :
         {std::pair<std::string, double>{"mu_s", truth.mu_s},
          {"b", truth.b},
          {"A", truth.A}})
      {
        INFO(name << " = " << doc["parameters"][name] << ", ci95 "
                  << doc["uncertainty"][name]["ci95"]);
        CHECK(std::abs(doc["parameters"][name].get<double>() - value) <=
              3 * doc["uncertainty"][name]["stderr"].get<double>());
      }
    CHECK(back.A == doc["parameters"]["A"].get<double>());
    CHECK(back.d == 0.0022);
    const auto &fit = doc["fit"];
    CHECK(fit["n_points"] == fit["fluidity_equation"]["stencil_bins"]);
    CHECK(fit["fluidity_equation"]["cv_comparable"] == false);
    CHECK(std::isfinite(fit["cv_rmse"].get<double>()));
    CHECK(fit["selected_by"] == "--model");
    CHECK(contains(fit["weights"].get<std::string>(), "equal"));
    // The local limit is reported; in this quasi-static band (I < 1e-2) it
    // misreads mu_s and b.
    const auto &local = fit["local_limit"];
    REQUIRE(local["status"] == "ok");
    WARN("local limit: mu_s " << local["parameters"]["mu_s"] << ", b "
                              << local["parameters"]["b"]);
    CHECK(local["parameters"]["mu_s"].get<double>() < truth.mu_s - 0.02);
    // Without --model the held-out error chooses among the mu families only.
    r = run_cli({"calibrate", path, "-o", dir / "best.json"});
    REQUIRE(r.status == 0);
    CHECK(contains(r.out, "nonlocal_fluidity: mu_s "));
    const auto best = read_json(dir / "best.json");
    CHECK(best["model"] != "nonlocal_fluidity");
    CHECK(best["fit"]["best_by_cv"] != "nonlocal_fluidity");
    bool listed = false;
    for (const auto &c : best["candidates"])
      if (c["model"] == "nonlocal_fluidity")
        listed =
          c["status"] == "ok" && c["parameters"]["A"] == doc["parameters"]["A"];
    CHECK(listed);
  }
  SECTION(
    "no curvature, too few stencil bins: parameters/A, exit 2, nothing written")
  {
    auto refused = [&](const FieldsData  &f,
                       const std::string &name,
                       const std::string &reason) {
      const std::string path = dir / (name + ".h5");
      write_fields(path, f);
      const CliResult r = run_cli({"calibrate",
                                   path,
                                   "-o",
                                   dir / (name + ".json"),
                                   "--model",
                                   "nonlocal_fluidity"});
      INFO(name << ": " << r.err);
      CHECK(r.status == 2);
      CHECK(contains(r.err, "parameters/A"));
      CHECK(contains(r.err, reason));
      CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
      CHECK_FALSE(fs::exists(dir / (name + ".json")));
    };
    FieldsData  flat = synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 4));
    auto       &gd   = flat.fields["strain_rate"];
    const auto &mu   = flat.fields["mu"];
    for (std::size_t b = 0; b < gd.size(); ++b)
      if (std::isfinite(gd[b]))
        gd[b] = 0.5 * mu[b]; // g = 0.5 /s everywhere: lap g = 0
    refused(flat, "flat", "no curvature");
    FieldsData holes = synthetic_nonlocal_fields(truth, nonlocal_grid(2e-4, 5));
    for (std::size_t b = 0; b < holes.fields["pressure"].size(); ++b)
      if ((b % holes.n_r()) % 3 == 2)
        holes.fields["pressure"][b] = NAN; // every third column has no data
    refused(holes, "holes", "only 0 of the");
  }
}
