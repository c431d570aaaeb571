// The anisotropy's evolution law (DESIGN.md): its CVODES integration, the
// sensitivities, and the fit of beta on windows, or its refusal.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "calibration/evolution.h"
#include "calibration/fit_models.h"

using namespace shearband;
using namespace shearband::calibration;

TEST_CASE("calibration: the evolution law with CVODES and its sensitivities",
          "[calibration]")
{
  const EvolutionParameters p{3.0, 0.35, 0.05};
  SECTION("constant strain rate: CVODES against the closed form")
  {
    TransientData w;
    for (int k = 1; k <= 40; ++k)
      w.t.push_back(0.05 * k), w.gamma_dot.push_back(0.7), w.a.push_back(0);
    const EvolutionSolution s   = integrate_evolution(w, p, false);
    double                  err = 0;
    for (std::size_t k = 0; k < w.size(); ++k)
      {
        const double exact =
          p.a_ss + (p.a_0 - p.a_ss) * std::exp(-p.beta * 0.7 * w.t[k]);
        err = std::max(err, std::abs(s.a[k] - exact));
      }
    INFO("max error " << err << " in " << s.steps << " steps");
    CHECK(err < 1e-8);
    const auto closed = evolution_closed_form(w, p);
    CHECK(closed[10] ==
          Approx(p.a_ss + (p.a_0 - p.a_ss) * std::exp(-p.beta * 0.7 * w.t[10]))
            .epsilon(1e-14));
  }
  SECTION(
    "a varying strain rate (piecewise linear) against the closed form with Gamma(t)")
  {
    TransientData w;
    for (int k = 0; k <= 30; ++k)
      w.t.push_back(0.1 * k), w.gamma_dot.push_back(0.2 + 0.5 * std::sin(k)),
        w.a.push_back(0);
    for (auto &g : w.gamma_dot)
      g = std::abs(g);
    const EvolutionSolution s      = integrate_evolution(w, p, false);
    const auto              closed = evolution_closed_form(w, p);
    double                  err    = 0;
    for (std::size_t k = 0; k < w.size(); ++k)
      err = std::max(err, std::abs(s.a[k] - closed[k]));
    INFO("max error " << err);
    CHECK(err < 1e-8);
  }
  SECTION(
    "forward sensitivities against central finite differences (relative 1e-6)")
  {
    TransientData w;
    for (int k = 1; k <= 25; ++k)
      w.t.push_back(0.08 * k), w.gamma_dot.push_back(0.5 + 0.02 * k),
        w.a.push_back(0);
    const EvolutionSolution s       = integrate_evolution(w, p, true);
    const double            base[3] = {p.beta, p.a_ss, p.a_0};
    for (int j = 0; j < 3; ++j)
      {
        double plus[3]  = {base[0], base[1], base[2]},
               minus[3] = {base[0], base[1], base[2]};
        const double h  = 1e-4 * std::max(std::abs(base[j]), 0.1);
        plus[j] += h;
        minus[j] -= h;
        // Tight tolerances for the differenced solves: their noise is rtol |a|
        // / h.
        const EvolutionTolerances tight{1e-13, 1e-15};
        const auto                ap =
          integrate_evolution(w, {plus[0], plus[1], plus[2]}, false, tight).a;
        const auto am =
          integrate_evolution(w, {minus[0], minus[1], minus[2]}, false, tight)
            .a;
        double err = 0, scale = 0;
        for (std::size_t k = 0; k < w.size(); ++k)
          {
            err   = std::max(err,
                           std::abs((ap[k] - am[k]) / (2 * h) -
                                    s.sensitivity(k, j)));
            scale = std::max(scale, std::abs(s.sensitivity(k, j)));
          }
        INFO("parameter " << j << ": max |FD - CVODES| " << err << ", max |s| "
                          << scale);
        CHECK(err <= 1e-6 * scale);
      }
    // And the exact sensitivities of the closed form (constant-rate pieces
    // integrate exactly).
    const auto gamma = w.accumulated_strain();
    for (std::size_t k = 0; k < w.size(); ++k)
      {
        const double e = std::exp(-p.beta * gamma[k]);
        CHECK(s.sensitivity(k, 0) ==
              Approx(-(p.a_0 - p.a_ss) * gamma[k] * e).epsilon(1e-6));
        CHECK(s.sensitivity(k, 1) == Approx(1 - e).epsilon(1e-6));
        CHECK(s.sensitivity(k, 2) == Approx(e).epsilon(1e-6));
      }
  }
  SECTION("Gauss-Newton recovers beta, a_ss, a_0 inside its 95 % intervals")
  {
    std::mt19937_64                  rng(9);
    std::normal_distribution<double> normal(0.0, 1.0);
    int                              covered[3] = {0, 0, 0};
    const int                        trials     = 20;
    for (int trial = 0; trial < trials; ++trial)
      {
        TransientData w;
        for (int k = 1; k <= 20; ++k)
          w.t.push_back(0.1 * k), w.gamma_dot.push_back(1.0);
        w.a = evolution_closed_form(w, p);
        for (auto &a : w.a)
          a += 0.005 * normal(rng);
        w.a_stderr.assign(w.size(), 0.005);
        const FitResult r        = fit_evolution(w);
        const double    truth[3] = {p.beta, p.a_ss, p.a_0};
        for (int j = 0; j < 3; ++j)
          covered[j] += r.lower[j] <= truth[j] && truth[j] <= r.upper[j];
        CHECK(r.iterations < 30);
      }
    INFO("coverage beta " << covered[0] << ", a_ss " << covered[1] << ", a_0 "
                          << covered[2] << " of " << trials);
    for (int j = 0; j < 3; ++j)
      CHECK(covered[j] >= 16); // 95 %: P(<= 15 of 20) = 1.6 %
    TransientData exact;
    for (int k = 1; k <= 10; ++k)
      exact.t.push_back(0.2 * k), exact.gamma_dot.push_back(1.0);
    exact.a           = evolution_closed_form(exact, p);
    const FitResult r = fit_evolution(exact);
    CHECK(r.theta[0] == Approx(p.beta).epsilon(1e-6));
    CHECK(r.theta[1] == Approx(p.a_ss).epsilon(1e-6));
    CHECK(r.theta[2] == Approx(p.a_0).epsilon(1e-6));
  }
  SECTION("a large beta integrates: CVODES works in the strain, where the "
          "coefficient is constant")
  {
    // Rates that jump by a factor 10 from window to window, and betas whose
    // start-up is over within a small fraction of the first window: in the
    // time this failed (flag -3/-4 at t = 0).
    TransientData w;
    for (int k = 1; k <= 30; ++k)
      w.t.push_back(0.1 * k), w.gamma_dot.push_back(k % 2 ? 0.1 : 1.0),
        w.a.push_back(0);
    // 3e4: beta Gamma up to 9e3 (CVODES); 1e30: exp(-beta Gamma) underflows
    // from the first window on (a = a_ss exactly).
    for (const double beta : {1e2, 1e4, 3e4, 1e30})
      {
        const EvolutionParameters big{beta, 0.35, 0.05};
        const EvolutionSolution   s      = integrate_evolution(w, big, true);
        const auto                closed = evolution_closed_form(w, big);
        for (std::size_t k = 0; k < w.size(); ++k)
          CHECK(s.a[k] == Approx(closed[k]).margin(1e-9));
      }
  }
  SECTION("a start-up over by the first window is refused, naming beta and "
          "the window")
  {
    // beta = 300: the change is over by a strain of 0.02; the first window
    // is at a strain of 0.1.
    std::mt19937_64                  rng(4);
    std::normal_distribution<double> normal(0.0, 1.0);
    TransientData                    w;
    for (int k = 1; k <= 40; ++k)
      w.t.push_back(0.1 * k), w.gamma_dot.push_back(1.0);
    w.a = evolution_closed_form(w, {300.0, 0.35, 0.05});
    for (auto &a : w.a)
      a += 0.005 * normal(rng);
    w.a_stderr.assign(w.size(), 0.005);
    try
      {
        fit_evolution(w);
        FAIL("no refusal");
      }
    catch (const NotIdentifiable &e)
      {
        CHECK(e.parameter() == "beta");
        INFO(e.what());
        CHECK(std::string(e.what()).find("first window (at a strain of 0.1)") !=
              std::string::npos);
      }
  }
  SECTION("too few windows name beta")
  {
    const TransientData w =
      TransientData::from_strain({0.1, 0.2, 0.3}, {0.1, 0.2, 0.25});
    try
      {
        fit_evolution(w);
        FAIL("no error");
      }
    catch (const NotIdentifiable &e)
      {
        CHECK(e.parameter() == "beta");
      }
  }
}
