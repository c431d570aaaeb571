// The seed's claims measured on synthetic bins with a known answer.
#include <catch2/catch.hpp>

#include <random>

#include "calibration/claims.h"
#include "calibration/selection.h"

using namespace shearband;
using namespace shearband::calibration;

namespace
{

  // N bins whose sigma_rz is SHIFT standard errors plus unit normal noise (in
  // standard errors of 2 Pa), against |tau| = 10 Pa.
  Selection
  sigma_rz_bins(std::size_t n, double shift, unsigned seed)
  {
    std::mt19937                     rng(seed);
    std::normal_distribution<double> noise(0.0, 1.0);
    Selection                        sel;
    for (std::size_t i = 0; i < n; ++i)
      {
        Bin b;
        b.sigma_rz_stderr = 2.0;
        b.sigma_rz        = (shift + noise(rng)) * b.sigma_rz_stderr;
        b.tau             = 10.0;
        sel.bins.push_back(b);
      }
    return sel;
  }

} // namespace

TEST_CASE("claim 6: sigma_rz against its own standard errors",
          "[calibration][claims]")
{
  SECTION("sigma_rz exactly zero plus noise is consistent with zero")
  {
    // Each of the two criteria rejects a true zero in about 5 % of the
    // realizations (the fraction a little less: the t threshold of 19 degrees
    // of freedom is above the normal one): at most ~10 % together.
    int    rejected     = 0;
    double median_abs_z = 0, rms_z = 0;
    for (unsigned seed = 0; seed < 200; ++seed)
      {
        const auto j = sigma_rz_claim(sigma_rz_bins(150, 0.0, seed), 20);
        REQUIRE(j["status"] == "ok");
        rejected += !j["consistent_with_zero"].get<bool>();
        median_abs_z += j["median_abs_z"].get<double>() / 200;
        rms_z += j["rms_z"].get<double>() / 200;
      }
    CHECK(rejected <= 30); // 15 %: 10 % + 3.5 binomial standard errors
    // Means over the realizations: the half-normal median 0.674 and rms 1,
    // each within about 4 standard errors of the mean (0.0045, 0.004).
    CHECK(median_abs_z == Approx(0.674).margin(0.02));
    CHECK(rms_z == Approx(1.0).margin(0.02));
    const auto j = sigma_rz_claim(sigma_rz_bins(150, 0.0, 7), 20);
    CHECK(j["threshold_abs_z"].get<double>() == Approx(2.093).margin(1e-3));
    CHECK(j["tested_bins"] == 150);
  }
  SECTION("sigma_rz of three standard errors is not consistent with zero")
  {
    for (unsigned seed = 0; seed < 20; ++seed)
      {
        const auto j = sigma_rz_claim(sigma_rz_bins(150, 3.0, seed), 20);
        CHECK_FALSE(j["consistent_with_zero"].get<bool>());
        CHECK(j["fraction_beyond"].get<double>() > 0.4);
      }
  }
  SECTION("a small systematic shift is found by the mean z")
  {
    // 0.5 standard errors in every bin: few single bins stand out, the mean
    // over 400 does (0.5 against a range of 1.96 / 20 = 0.098).
    const auto j = sigma_rz_claim(sigma_rz_bins(400, 0.5, 3), 20);
    CHECK(j["mean_z"].get<double>() == Approx(0.5).margin(0.15));
    CHECK_FALSE(j["consistent_with_zero"].get<bool>());
  }
  SECTION("the ratio to |tau| is the magnitude, reported beside the test")
  {
    const auto j = sigma_rz_claim(sigma_rz_bins(150, 0.0, 1), 20);
    // median |N(0, 2)| / 10 = 0.674 * 2 / 10.
    CHECK(j["ratio"].get<double>() == Approx(0.135).margin(0.03));
  }
  SECTION("without standard errors the claim is not tested, and says why")
  {
    auto j = sigma_rz_claim(sigma_rz_bins(50, 0.0, 1), 1);
    CHECK(j["status"].get<std::string>().find("fewer than 2 blocks") !=
          std::string::npos);
    CHECK_FALSE(j.contains("consistent_with_zero"));
    Selection sel = sigma_rz_bins(50, 0.0, 1);
    for (auto &b : sel.bins)
      b.sigma_rz_stderr = NAN;
    j = sigma_rz_claim(sel, 20);
    CHECK(j["status"].get<std::string>().find("sigma_rz_stderr") !=
          std::string::npos);
    CHECK(j.contains("ratio"));
  }
}

TEST_CASE("claim 2: the anisotropy against mu_macro under both readings of "
          "sigma_D",
          "[calibration][claims]")
{
  // mu = 0.3 + noise 0.01 at pressures 50-150 Pa; the anisotropy 0.05 below mu
  // with our sigma_D and 0.05 above it with the Mohr-circle radius: the 95 %
  // envelope of mu (about 0.3 + 1.64 x 0.01) lies between the two.
  std::mt19937                     rng(11);
  std::normal_distribution<double> noise(0.0, 0.01);
  CalibrationBins                  bins;
  for (int i = 0; i < 400; ++i)
    {
      const double p = 50 + 0.25 * i, mu = 0.3 + noise(rng);
      bins.data.p.push_back(p);
      bins.data.gamma_dot.push_back(1.0);
      bins.data.I.push_back(1e-3);
      bins.mu.push_back(mu);
      bins.a.push_back(mu - 0.05);
      bins.a_mohr.push_back(mu + 0.05);
    }
  bins.data.d = 2e-3, bins.data.rho_p = 2000;
  const CalibrationOptions o;
  const auto               j = anisotropy_below_mu_macro_claim(bins, o);
  REQUIRE(j["readings"].size() == 2);
  CHECK(j["fraction_above"].get<double>() < 0.01);
  CHECK(j["readings"][0]["fraction_above"] == j["fraction_above"]);
  CHECK(j["readings"][1]["fraction_above"].get<double>() > 0.99);
  CHECK(j["reference_fraction_of_mu_above"].get<double>() ==
        Approx(0.05).margin(0.02));
}

TEST_CASE("claim 6: with few blocks, a zero sigma_rz is still consistent",
          "[calibration][claims]")
{
  // z of a zero sigma_rz over a standard error of 4 blocks is Student t with
  // 3 degrees of freedom (variance 3): the mean-z range must widen with it.
  std::mt19937                          rng(21);
  std::normal_distribution<double>      normal(0.0, 1.0);
  std::chi_squared_distribution<double> chi2(3.0);
  int                                   rejected = 0;
  for (int trial = 0; trial < 200; ++trial)
    {
      Selection sel;
      for (int i = 0; i < 150; ++i)
        {
          Bin b;
          b.sigma_rz_stderr = 2.0;
          b.sigma_rz        = 2.0 * normal(rng) / std::sqrt(chi2(rng) / 3.0);
          b.tau             = 10.0;
          sel.bins.push_back(b);
        }
      rejected += !sigma_rz_claim(sel, 4)["consistent_with_zero"].get<bool>();
    }
  CHECK(rejected <= 30); // two 5 % tests: about 10 %, + 3.5 standard errors
}

TEST_CASE(
  "claim 1: the verdict decides only on an AIC difference of 2 or more, "
  "and names an exponential form that was not fitted",
  "[calibration][claims]")
{
  auto claims_with = [](const nlohmann::json &yield) {
    nlohmann::json claims = nlohmann::json::object();
    for (const char *name : {"1_yield_surface",
                             "2_anisotropy_below_mu_macro",
                             "3_lower_envelope",
                             "4_shear_path",
                             "5_evolution",
                             "6_sigma_rz"})
      claims[name] = nlohmann::json::object();
    claims["1_yield_surface"] = yield;
    add_claim_verdicts(claims);
    return claims["1_yield_surface"]["verdict"];
  };
  // The seed system's sixth realization: exponential by 0.15.
  const auto close = claims_with({{"aic_linear_minus_exponential", 0.146},
                                  {"nonlinear", true},
                                  {"chosen", "exponential"}});
  CHECK(close["holds"].is_null());
  CHECK(close["value"].get<double>() == Approx(0.146));
  CHECK(close["why"].get<std::string>().find("below 2") != std::string::npos);
  const auto clear = claims_with({{"aic_linear_minus_exponential", 5.0},
                                  {"nonlinear", true},
                                  {"chosen", "exponential"}});
  CHECK(clear["holds"] == true);
  const auto against = claims_with({{"aic_linear_minus_exponential", -3.0},
                                    {"nonlinear", false},
                                    {"chosen", "linear"}});
  CHECK(against["holds"] == false);
  // Not fitted: no difference, and the exponential form's status is shown.
  const auto refused = claims_with(
    {{"nonlinear", false},
     {"chosen", "linear"},
     {"forms",
      {{{"form", "linear"}, {"aic", -3399.1}, {"status", "ok"}},
       {{"form", "exponential"},
        {"status", "failed: p_0: the fit ran to p_0 = 14076.4"}}}}});
  CHECK(refused["value"].is_null());
  CHECK(refused["holds"] == false);
  CHECK(refused["why"].get<std::string>().find("p_0 = 14076.4") !=
        std::string::npos);
}
