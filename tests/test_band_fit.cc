// The erf shear-band fitter (DESIGN.md §3) on synthetic profiles.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "common/band_fit.h"

using namespace shearband;

TEST_CASE("band fit: exact, noisy (coverage of its own error bars), degenerate",
          "[band]")
{
  const double        rc = 0.07, width = 0.011;
  std::vector<double> r, y;
  for (int k = 0; k < 40; ++k)
    r.push_back(0.015 + k * 0.0025);
  auto profile = [&](double noise, std::mt19937_64 &rng) {
    std::normal_distribution<double> n(0.0, noise);
    y.clear();
    for (double x : r)
      y.push_back(0.5 + 0.5 * std::erf((x - rc) / width) +
                  (noise > 0 ? n(rng) : 0.0));
  };
  std::mt19937_64 rng(11);

  SECTION("exact data")
  {
    profile(0, rng);
    const auto f = fit_band(r, y);
    REQUIRE(f.ok);
    CHECK(f.R_c == Approx(rc).margin(1e-9));
    CHECK(f.W == Approx(width).margin(1e-9));
    CHECK(f.rms_residual < 1e-10);
    CHECK(f.n_points == 40);
  }
  SECTION(
    "noise 0.03: the truth lies within the reported 1-sigma about 68 % of the time")
  {
    const int trials = 200;
    int       rc_in = 0, w_in = 0, rc_far = 0, w_far = 0;
    for (int t = 0; t < trials; ++t)
      {
        profile(0.03, rng);
        const auto f = fit_band(r, y, std::vector<double>(r.size(), 0.03));
        REQUIRE(f.ok);
        rc_in += std::abs(f.R_c - rc) <= f.R_c_stderr;
        w_in += std::abs(f.W - width) <= f.W_stderr;
        rc_far += std::abs(f.R_c - rc) > 4 * f.R_c_stderr;
        w_far += std::abs(f.W - width) > 4 * f.W_stderr;
      }
    INFO("1-sigma coverage: R_c " << rc_in << "/" << trials << ", W " << w_in
                                  << "/" << trials);
    // Binomial(200, 0.683): mean 137, sd 6.6; accept +-4 sd.
    CHECK(rc_in > 110);
    CHECK(rc_in < 164);
    CHECK(w_in > 110);
    CHECK(w_in < 164);
    CHECK(rc_far == 0);
    CHECK(w_far == 0);
  }
  SECTION("without sigma the error bars come from the residuals")
  {
    profile(0.03, rng);
    const auto f = fit_band(r, y);
    REQUIRE(f.ok);
    CHECK(f.rms_residual == Approx(0.03).epsilon(0.3));
    CHECK(std::abs(f.R_c - rc) < 4 * f.R_c_stderr);
  }
  SECTION("no band, too few points, NaN bins")
  {
    const auto flat = fit_band(r, std::vector<double>(r.size(), 0.1));
    CHECK_FALSE(flat.ok);
    CHECK(flat.why.find("never crosses") != std::string::npos);
    CHECK_FALSE(fit_band({0.05, 0.06, 0.07}, {0.0, 0.5, 1.0}).ok);
    // A gentle ramp through 1/2 (a field that has not localised): its erf is
    // wider than the data's span, and is no band.
    std::vector<double> ramp(r.size());
    for (std::size_t k = 0; k < r.size(); ++k)
      ramp[k] = 0.45 + 0.1 * (r[k] - r.front()) / (r.back() - r.front());
    const auto wide = fit_band(r, ramp);
    CHECK_FALSE(wide.ok);
    CHECK(wide.why.find("inside the data") != std::string::npos);
    profile(0, rng);
    y[3]         = NAN; // a bin without data is skipped, not fitted
    const auto f = fit_band(r, y);
    REQUIRE(f.ok);
    CHECK(f.n_points == 39);
    CHECK(f.R_c == Approx(rc).margin(1e-9));
  }
}
