// The calibration on the flow (flowfit/): synthetic omega from the solver with
// known parameters plus noise at the DEM's standard errors is fitted back, the
// truth inside the 95 % intervals over several noise seeds; a field with no
// band is refused naming the parameter.
#include <catch2/catch.hpp>

#include <cmath>
#include <iostream>
#include <random>
#include <sstream>
#include <vector>

#include "calibration/laws.h"
#include "calibration/selection.h"
#include "common/errors.h"
#include "continuum/continuum.h"
#include "continuum_fixtures.h"
#include "flowfit/flow_calibration.h"

using namespace shearband;
using namespace shearband::continuum;

namespace
{

  // Bin centres of a 2.5 mm x 2.7 mm grid in the seed cell (H = 24 mm), two
  // diameters from the walls and the surface (the selection of the
  // calibration).
  void
  bin_centres(const ProblemData   &d,
              std::vector<double> &r,
              std::vector<double> &z)
  {
    const double dmean = 2.2e-3;
    for (double rr = d.R_i + 1.25e-3; rr < d.R_o; rr += 2.5e-3)
      for (double zz = 1.35e-3; zz < d.H; zz += 2.7e-3)
        if (rr > d.R_i + 2 * dmean && rr < d.R_o - 2 * dmean &&
            zz > 2 * dmean && zz < d.H - 2 * dmean)
          r.push_back(rr), z.push_back(zz);
  }

  struct Coverage
  {
    std::vector<int> inside;
    int              fits = 0;
  };

  // Fits FREE of TRUTH back from omega(TRUTH) + noise sigma, for SEEDS noise
  // seeds.
  Coverage
  recover(const ProblemData                         &d,
          const law::Law                            &truth,
          const std::vector<flowfit::FreeParameter> &free,
          const std::vector<std::vector<double>>    &starts,
          double                                     sigma,
          int                                        seeds)
  {
    flowfit::FlowData data;
    bin_centres(d, data.r, data.z);
    Solver exact(d, truth);
    exact.run();
    const std::vector<double> omega =
      exact.sensitivities({}, data.r, data.z).omega;
    Coverage c;
    c.inside.assign(free.size(), 0);
    for (int seed = 1; seed <= seeds; ++seed)
      {
        std::mt19937                     rng(seed);
        std::normal_distribution<double> noise(0.0, sigma);
        data.omega_over_Omega.clear();
        data.sigma.assign(data.r.size(), sigma);
        for (const double w : omega)
          data.omega_over_Omega.push_back(w / d.Omega + noise(rng));
        // The start: the truth's other parameters, the free ones from the grid.
        law::Law start = truth;
        for (std::size_t j = 0; j < free.size(); ++j)
          law::set_parameter(start,
                             law::parameter_of(truth, free[j].name),
                             starts.front()[j]);
        std::ostringstream           log;
        const flowfit::FlowCandidate f =
          flowfit::fit_flow(d, start, free, starts, data, {}, log);
        std::cout << "flow fit " << law::model_name(truth) << " seed " << seed
                  << ": " << log.str();
        REQUIRE(f.ok());
        ++c.fits;
        for (std::size_t j = 0; j < free.size(); ++j)
          {
            const double t =
              law::parameter_value(truth,
                                   law::parameter_of(truth, free[j].name));
            // The interval law.json states: symmetric on log theta (the fit's
            // scale).
            const double theta  = f.fit.theta[j],
                         factor = std::exp(f.fit.t_quantile * f.fit.stderr_[j] /
                                           theta);
            c.inside[j] += theta / factor <= t && t <= theta * factor;
          }
      }
    return c;
  }

} // namespace

TEST_CASE(
  "flow calibration: synthetic flow of a known law is recovered inside its intervals",
  "[flow][flowfit]")
{
  // Noise 0.02 in omega/Omega: the DEM's block standard errors in the band of
  // the quick scene.
  const double sigma = 0.02;
  const int    seeds = 4;
  SECTION("nonlocal_fluidity: b and A at a given mu_s")
  {
    ProblemData    d = test::split_bottom_seed(1, 3);
    const law::Law truth =
      law::NonlocalFluidity{0.1, 10.0, 0.3, 2.2e-3, 2000.0};
    const Coverage c =
      recover(d,
              truth,
              {{"b", 1e-3, 1e5, "", ""}, {"A", 1e-3, 10, "", ""}},
              {{3.0, 0.1}, {3.0, 0.6}},
              sigma,
              seeds);
    // 95 % intervals: each parameter inside in at least 3 of 4 seeds (P(fewer)
    // = 1.4 % each).
    CHECK(c.inside[0] >= seeds - 1);
    CHECK(c.inside[1] >= seeds - 1);
  }
  SECTION("stretched_exponential: gamma_dot_0 and alpha at a given mu_max(p)")
  {
    ProblemData    d     = test::split_bottom_seed(2, 2);
    const law::Law truth = law::StretchedExponential{
      {law::YieldSurface::Form::constant, 0.3, 0, 0, 1}, 0.1, 0.4, 0};
    const Coverage c =
      recover(d,
              truth,
              {{"gamma_dot_0", 1e-5, 1e3, "", ""}, {"alpha", 0.01, 20, "", ""}},
              {{0.03, 0.3}, {0.3, 0.3}, {0.03, 1.0}},
              sigma,
              seeds);
    CHECK(c.inside[0] >= seeds - 1);
    CHECK(c.inside[1] >= seeds - 1);
  }
}

TEST_CASE(
  "flow calibration: a field with no band is refused, naming the parameter",
  "[flow][flowfit]")
{
  FieldsData f;
  f.r   = {0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.10};
  f.z   = {0.005, 0.01, 0.015};
  f.R_i = 0.0147, f.R_s = 0.085, f.R_o = 0.11, f.H = 0.024, f.Omega = 0.126,
  f.d_mean = 2.2e-3, f.rho_p = 2000;
  f.add("omega_over_Omega");
  calibration::Selection sel;
  for (std::size_t iz = 0; iz < f.n_z(); ++iz)
    for (std::size_t ir = 0; ir < f.n_r(); ++ir)
      {
        calibration::Bin b;
        b.iz = iz, b.ir = ir, b.r = f.r[ir], b.z = f.z[iz];
        sel.bins.push_back(b);
      }
  for (const double level : {0.0, 1.0})
    { // everything at rest, everything turning
      for (auto &v : f.fields["omega_over_Omega"])
        v = level + 0.01 * (&v - f.fields["omega_over_Omega"].data()) / 27.0;
      try
        {
          flowfit::flow_data(f, sel, 0.01, "fields.h5", "A");
          FAIL("a field without a band was accepted");
        }
      catch (const InputError &e)
        {
          const std::string what = e.what();
          INFO(what);
          CHECK(what.find("parameters/A") != std::string::npos);
          CHECK(what.find("no shear band") != std::string::npos);
        }
    }
}

TEST_CASE(
  "flow calibration: a parameter that runs to its bound gives the limit law, the others fitted",
  "[flow][flowfit]")
{
  // Synthetic flow of the nonlocal law at b = 10, A = 0.3. With b's upper bound
  // at 12 the fit ends within the margin (3x) of it: the refit fixes b = 12
  // (the limit law of that bound) and fits A alone, at the noise level. With
  // the wide bounds the same data give no limit.
  ProblemData    d     = test::split_bottom_seed(1, 3);
  const law::Law truth = law::NonlocalFluidity{0.1, 10.0, 0.3, 2.2e-3, 2000.0};
  flowfit::FlowData data;
  bin_centres(d, data.r, data.z);
  Solver exact(d, truth);
  exact.run();
  const std::vector<double> omega =
    exact.sensitivities({}, data.r, data.z).omega;
  const double                     sigma = 0.02;
  std::mt19937                     rng(5);
  std::normal_distribution<double> noise(0.0, sigma);
  for (const double w : omega)
    data.omega_over_Omega.push_back(w / d.Omega + noise(rng));
  data.sigma.assign(data.r.size(), sigma);
  const law::Law start = law::NonlocalFluidity{0.1, 3.0, 0.1, 2.2e-3, 2000.0};
  const std::vector<std::vector<double>> starts = {{3.0, 0.1}, {3.0, 0.6}};
  std::ostringstream                     log;
  const flowfit::FreeParameter           A = {
              "A", 1e-3, 10, "the local limit", "the cell's size"};
  const flowfit::FlowCandidate f = flowfit::fit_flow_or_limit(
    d,
    start,
    {{"b", 1e-3, 12, "no local rheology", "b capped at 12"}, A},
    starts,
    data,
    {},
    log);
  INFO(log.str());
  REQUIRE(f.ok());
  REQUIRE(f.limit.is_object());
  CHECK(f.limit["parameter"] == "b");
  CHECK(f.limit["bound"] == "upper");
  CHECK(f.limit["law"] == "b capped at 12");
  CHECK(std::get<law::NonlocalFluidity>(f.law).b == 12.0);
  REQUIRE(f.free == std::vector<std::string>{"A"});
  CHECK(f.rms ==
        Approx(sigma).epsilon(0.25)); // the limit law fits at the noise level
  const flowfit::FlowCandidate wide = flowfit::fit_flow_or_limit(
    d, start, {{"b", 1e-3, 1e5, "", ""}, A}, starts, data, {}, log);
  REQUIRE(wide.ok());
  CHECK(wide.limit.is_null());
  CHECK(wide.free.size() == 2);
}
