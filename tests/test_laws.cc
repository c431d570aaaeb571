// The law value types (calibration/laws.h): closed-form values, derivatives
// against central finite differences (relative 1e-6), law.json round trips and
// input errors.
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "calibration/laws.h"
#include "common/errors.h"

using namespace shearband;
using namespace shearband::law;
using nlohmann::json;

namespace
{

  YieldSurface
  constant_surface(double m)
  {
    return {YieldSurface::Form::constant, m, 0, 0, 1};
  }
  YieldSurface
  linear_surface()
  {
    return {YieldSurface::Form::linear, 0.3, 2e-4, 0, 1};
  }
  YieldSurface
  exponential_surface()
  {
    return {YieldSurface::Form::exponential, 0.28, 0, 0.12, 150.0};
  }

  // One law of each kind (and each yield-surface form), with physical
  // magnitudes.
  std::vector<Law>
  sample_laws()
  {
    return {
      PowerLaw{0.4, 2.0, 0.2},
      PowerLaw{0.5, 1.0, 1.3},
      StretchedExponential{constant_surface(0.35), 0.8, 0.45, 25.0},
      StretchedExponential{linear_surface(), 1.5, 0.3, 10.0},
      StretchedExponential{exponential_surface(), 0.5, 0.7, 3.0},
      MuOfI{0.38, 0.64, 0.279, 2.2e-3, 2000.0},
      RateIndependent{exponential_surface()},
      RateIndependent{linear_surface()},
      NonlocalFluidity{0.3819, 0.9377, 0.48, 2.2e-3, 2500.0},
    };
  }

  // Central difference with relative step h; truncation ~h^2, rounding
  // ~1e-16/h.
  template <class F>
  double
  central_difference(F f, double x)
  {
    const double h = 1e-5 * x;
    return (f(x + h) - f(x - h)) / (2 * h);
  }

  void
  check_derivatives(const Law &l, double gamma_dot, double p)
  {
    const MuValue v = evaluate(l, gamma_dot, p);
    const double  fd_g =
      central_difference([&](double g) { return evaluate(l, g, p).mu; },
                         gamma_dot);
    const double fd_p =
      central_difference([&](double q) { return evaluate(l, gamma_dot, q).mu; },
                         p);
    INFO(model_name(l) << " at gamma_dot = " << gamma_dot << ", p = " << p
                       << ": mu = " << v.mu << ", dmu/dgamma_dot = "
                       << v.dmu_dgamma_dot << " (FD " << fd_g
                       << "), dmu/dp = " << v.dmu_dp << " (FD " << fd_p << ")");
    REQUIRE(std::isfinite(v.mu));
    // Relative 1e-6, plus a floor of 1e-9 of the natural scale mu/x (above the
    // FD rounding error ~1e-11 mu/x) so that a derivative that is zero
    // (rate-independent) is checked too.
    CHECK(std::abs(v.dmu_dgamma_dot - fd_g) <=
          1e-6 * std::abs(fd_g) + 1e-9 * std::abs(v.mu) / gamma_dot);
    CHECK(std::abs(v.dmu_dp - fd_p) <=
          1e-6 * std::abs(fd_p) + 1e-9 * std::abs(v.mu) / p);
  }

  std::string
  error_of(const json &document)
  {
    try
      {
        law_from_json(document, "law.json");
      }
    catch (const InputError &e)
      {
        return e.what();
      }
    return "";
  }

} // namespace

TEST_CASE("laws: closed-form values and finite-difference derivatives",
          "[laws]")
{
  SECTION("values against the formulas")
  {
    CHECK(evaluate(PowerLaw{0.4, 2.0, 0.5}, 8.0, 10.0).mu ==
          Approx(0.8).epsilon(1e-14));
    const double e = 1.0 - std::exp(-std::pow(2.0, 0.5));
    CHECK(evaluate(StretchedExponential{constant_surface(0.35), 0.5, 0.5, 1.0},
                   1.0,
                   10.0)
            .mu == Approx(0.35 * e).epsilon(1e-14));
    // linear mu_max(p) = 0.3 + 2e-4 p; exponential mu_max = 0.28 + 0.12
    // exp(-p/150)
    CHECK(linear_surface().value(500.0) == Approx(0.4).epsilon(1e-14));
    CHECK(exponential_surface().value(150.0) ==
          Approx(0.28 + 0.12 / std::exp(1.0)).epsilon(1e-14));
    CHECK(evaluate(RateIndependent{exponential_surface()}, 3.0, 0.0).mu ==
          Approx(0.40).epsilon(1e-14));
    // mu(I) at I = I_0 is the midpoint; I = gamma_dot d / sqrt(p / rho_p)
    const MuOfI  mi{0.38, 0.64, 0.279, 2e-3, 2000.0};
    const double p = 100.0, gamma_dot = 0.279 * std::sqrt(p / 2000.0) / 2e-3;
    CHECK(evaluate(mi, gamma_dot, p).mu == Approx(0.51).epsilon(1e-13));
    CHECK(evaluate(mi, 0.0, p).mu == 0.38);
    CHECK(evaluate(mi, 1.0, 0.0).mu == 0.64); // no confinement: the mu_2 limit
  }
  SECTION("nonlocal fluidity: g_loc, xi and the local limit mu_s + b I")
  {
    const NonlocalFluidity nl{0.3819, 0.9377, 0.48, 2.2e-3, 2500.0};
    const double           p = 200.0, mu = 0.45;
    const double           c = std::sqrt(p / 2500.0) / (0.9377 * 2.2e-3);
    CHECK(nl.g_loc(mu, p).value ==
          Approx(c * (1 - 0.3819 / mu)).epsilon(1e-14));
    CHECK(nl.g_loc(0.3, p).value == 0.0);
    CHECK(nl.xi(mu).value ==
          Approx(0.48 * 2.2e-3 / std::sqrt(mu - 0.3819)).epsilon(1e-14));
    // g = gamma_dot / mu equals g_loc(mu) for the local mu
    const double gamma_dot = 3.0;
    const double mu_local  = evaluate(nl, gamma_dot, p).mu;
    CHECK(gamma_dot / mu_local ==
          Approx(nl.g_loc(mu_local, p).value).epsilon(1e-12));
    for (double m : {0.39, 0.45, 0.6, 0.2})
      {
        const double fd_mu =
          central_difference([&](double x) { return nl.g_loc(x, p).value; }, m);
        const double fd_p =
          central_difference([&](double q) { return nl.g_loc(m, q).value; }, p);
        const double fd_xi =
          central_difference([&](double x) { return nl.xi(x).value; }, m);
        INFO("mu = " << m);
        CHECK(nl.g_loc(m, p).d_dmu ==
              Approx(fd_mu).epsilon(1e-6).margin(1e-12));
        CHECK(nl.g_loc(m, p).d_dp == Approx(fd_p).epsilon(1e-6).margin(1e-12));
        CHECK(nl.xi(m).d_dmu == Approx(fd_xi).epsilon(1e-6));
      }
  }
  SECTION("derivatives of every law against central differences")
  {
    for (const Law &l : sample_laws())
      for (double gamma_dot : {1e-3, 0.07, 1.0, 40.0})
        for (double p : {0.5, 30.0, 400.0})
          check_derivatives(l, gamma_dot, p);
  }
  SECTION("yield surfaces: d mu_max / dp against central differences")
  {
    for (const YieldSurface &y :
         {linear_surface(), exponential_surface(), constant_surface(0.3)})
      for (double p : {1.0, 100.0, 1000.0})
        {
          const double fd =
            central_difference([&](double q) { return y.value(q); }, p);
          CHECK(y.derivative(p) == Approx(fd).epsilon(1e-6).margin(1e-13));
        }
  }
  SECTION("the limits at gamma_dot = 0 and bad arguments")
  {
    CHECK(evaluate(PowerLaw{0.4, 2.0, 0.5}, 0.0, 10.0).mu == 0.0);
    CHECK(
      std::isinf(evaluate(PowerLaw{0.4, 2.0, 0.5}, 0.0, 10.0).dmu_dgamma_dot));
    CHECK(evaluate(StretchedExponential{constant_surface(0.3), 1.0, 1.0, 1.0},
                   0.0,
                   10.0)
            .dmu_dgamma_dot == Approx(0.3).epsilon(1e-14));
    CHECK_THROWS_AS(evaluate(PowerLaw{0.4, 2.0, 0.5}, -1.0, 10.0),
                    std::domain_error);
    CHECK_THROWS_AS(evaluate(PowerLaw{0.4, 2.0, 0.5}, 1.0, -1.0),
                    std::domain_error);
    CHECK_THROWS_AS(evaluate(PowerLaw{0.4, 2.0, 0.5}, std::nan(""), 1.0),
                    std::domain_error);
    CHECK_THROWS_AS(evaluate(NonlocalFluidity{0.38, 0.9, 0.48, 2e-3, 2500},
                             1.0,
                             0.0),
                    std::domain_error);
  }
}

TEST_CASE("laws: law.json round trips and input errors", "[laws]")
{
  SECTION("every law survives law_to_json -> text -> law_from_json unchanged")
  {
    for (const Law &l : sample_laws())
      {
        const std::string text = law_to_json(l).dump();
        const Law         back = law_from_json(json::parse(text), "round.json");
        INFO(text);
        CHECK(model_name(back) == model_name(l));
        CHECK(parameters_to_json(back) == parameters_to_json(l));
        for (double gamma_dot : {0.01, 2.0})
          for (double p : {1.0, 300.0})
            {
              CHECK(evaluate(back, gamma_dot, p).mu ==
                    evaluate(l, gamma_dot, p).mu);
              CHECK(evaluate(back, gamma_dot, p).dmu_dp ==
                    evaluate(l, gamma_dot, p).dmu_dp);
            }
      }
  }
  SECTION("read_law_file reads a DESIGN §6 law.json with its other sections")
  {
    const std::string path = "test_laws_law.json";
    {
      std::ofstream out(path);
      out << R"({"model": "stretched_exponential",
                 "parameters": {"mu_max": 0.35, "gamma_dot_0": 0.8, "alpha": 0.45, "beta": 25.0,
                                "d": 2.2e-3, "rho_p": 2000},
                 "uncertainty": {"alpha": 0.01}, "fit": {"rmse": 0.01, "n_points": 90}})";
    }
    const Law l = read_law_file(path);
    std::remove(path.c_str());
    REQUIRE(std::holds_alternative<StretchedExponential>(l));
    const auto &s = std::get<StretchedExponential>(l);
    CHECK(s.mu_max.form == YieldSurface::Form::constant);
    CHECK(s.mu_max.mu_max == 0.35);
    CHECK(s.alpha == 0.45);
    CHECK(s.beta == 25.0);
  }
  SECTION(
    "missing, out-of-range, unknown and mistyped entries name file and entry")
  {
    const json good =
      law_to_json(StretchedExponential{exponential_surface(), 0.5, 0.7, 3.0});
    json missing = good;
    missing["parameters"].erase("alpha");
    CHECK_THAT(error_of(missing),
               Catch::Contains("law.json: entry 'parameters/alpha': missing"));
    json negative                         = good;
    negative["parameters"]["gamma_dot_0"] = -1.0;
    CHECK_THAT(error_of(negative),
               Catch::Contains(
                 "entry 'parameters/gamma_dot_0': -1 is out of range"));
    json unknown                  = good;
    unknown["parameters"]["alfa"] = 0.5;
    CHECK_THAT(error_of(unknown),
               Catch::Contains("entry 'parameters/alfa': unknown parameter"));
    json text                   = good;
    text["parameters"]["alpha"] = "0.5";
    CHECK_THAT(error_of(text),
               Catch::Contains("entry 'parameters/alpha': must be a number"));
    json form                         = good;
    form["parameters"]["mu_max_form"] = "cubic";
    CHECK_THAT(error_of(form),
               Catch::Contains(
                 "entry 'parameters/mu_max_form': 'cubic' is not allowed"));
    json exp_missing = good;
    exp_missing["parameters"].erase("p_0");
    CHECK_THAT(error_of(exp_missing),
               Catch::Contains("entry 'parameters/p_0': missing"));
    CHECK_THAT(error_of(
                 json{{"model", "bingham"}, {"parameters", json::object()}}),
               Catch::Contains("entry 'model': 'bingham' is not allowed"));
    CHECK_THAT(error_of(json{{"parameters", json::object()}}),
               Catch::Contains("entry 'model': missing"));
    CHECK_THAT(error_of(json{{"model", "mu_of_I"},
                             {"parameters",
                              {{"mu_s", 0.5},
                               {"mu_2", 0.4},
                               {"I_0", 0.3},
                               {"d", 1e-3},
                               {"rho_p", 2e3}}}}),
               Catch::Contains("entry 'parameters/mu_2': must be >= mu_s"));
    CHECK_THROWS_AS(read_law_file("no/such/law.json"), InputError);
  }
}
