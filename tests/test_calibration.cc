// The calibration (issue #4) end to end: fields.h5 -> law.json on synthetic
// fields files from known laws (recovery, coverage, the claims), and the named
// errors of degenerate and corrupt files. The fitting tools have their own
// files (test_least_squares.cc, test_evolution.cc, test_fluidity.cc).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "app/cli.h"
#include "calibration/calibrate.h"
#include "calibration/fit_models.h"
#include "calibration/fluidity.h"
#include "calibration/least_squares.h"
#include "calibration/synthetic.h"
#include "calibration_fixtures.h"
#include "common/errors.h"
#include "common/hdf5_file.h"

using namespace shearband;
using namespace shearband::calibration;
using namespace shearband::test;
namespace fs = std::filesystem;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace
{

  // The laws the synthetic files are generated from, with the names and true
  // values of the fitted parameters (power law: mu_ref at the fit's
  // gamma_dot_ref, see below).
  struct Truth
  {
    std::string model, form;
    law::Law    law;
  };

  std::vector<Truth>
  truths()
  {
    law::StretchedExponential se;
    se.mu_max.mu_max                 = 0.4;
    se.gamma_dot_0                   = 0.05;
    se.alpha                         = 0.5;
    law::StretchedExponential se_exp = se;
    se_exp.mu_max.form               = law::YieldSurface::Form::exponential;
    se_exp.mu_max.mu_max             = 0.35;
    se_exp.mu_max.delta              = 0.15;
    se_exp.mu_max.p_0                = 150;
    law::MuOfI           mi{0.3, 0.6, 0.005, 0.0022, 2000};
    law::PowerLaw        pl{0.35, 1.0, 0.05};
    law::RateIndependent ri;
    ri.mu_max.form   = law::YieldSurface::Form::linear;
    ri.mu_max.mu_max = 0.3;
    ri.mu_max.slope  = 2e-4;
    return {{"stretched_exponential", "constant", se},
            {"stretched_exponential", "exponential", se_exp},
            {"mu_of_I", "", mi},
            {"power_law", "", pl},
            {"rate_independent", "linear", ri}};
  }

  YieldForm
  form_of(const std::string &f)
  {
    return f == "linear"      ? YieldForm::linear :
           f == "exponential" ? YieldForm::exponential :
                                YieldForm::constant;
  }

  // The true parameter values in the fit's parametrisation.
  std::map<std::string, double>
  true_parameters(const Truth &t, const FitData &d)
  {
    nlohmann::json                p = law::parameters_to_json(t.law);
    std::map<std::string, double> out;
    for (const auto &[k, v] : p.items())
      if (v.is_number())
        out[k] = v.get<double>();
    if (t.model == "power_law")
      {
        // The fit fixes gamma_dot_ref at the geometric mean rate: mu_ref there.
        const auto fitted = std::get<law::PowerLaw>(
          power_law_model(d).to_law(Eigen::Vector2d(1.0, 1.0)));
        const auto &pl = std::get<law::PowerLaw>(t.law);
        out["mu_ref"] =
          pl.mu_ref * std::pow(fitted.gamma_dot_ref / pl.gamma_dot_ref, pl.n);
      }
    return out;
  }

  ModelSpec
  spec_of(const Truth &t, const FitData &d)
  {
    if (t.model == "stretched_exponential")
      return stretched_exponential_model(d, form_of(t.form));
    if (t.model == "rate_independent")
      return yield_surface_model(d, form_of(t.form));
    if (t.model == "mu_of_I")
      return mu_of_I_model(d);
    return power_law_model(d);
  }

} // namespace

TEST_CASE(
  "calibration: synthetic fields files from each law, recovery and coverage",
  "[calibration]")
{
  TempDir dir;
  SECTION(
    "fields.h5 -> law.json: the true family by held-out error, parameters inside their intervals")
  {
    unsigned seed = 7;
    for (const Truth &t : truths())
      {
        SyntheticOptions o;
        o.seed                 = seed++;
        const std::string path = dir / ("fields_" + t.model + t.form + ".h5");
        write_fields(path, synthetic_fields(t.law, o));
        const std::string  out = dir / ("law_" + t.model + t.form + ".json");
        std::ostringstream log;
        CalibrationOptions options;
        options.bootstrap        = 20;
        options.shearing_time    = 10.0;
        options.model            = t.model;
        const nlohmann::json doc = calibrate_file(path, out, options, log);
        INFO(t.model << " " << t.form << "\n" << log.str());
        CHECK(doc == read_json(out));
        CHECK(doc["model"] == t.model);
        // The held-out error picks the true family. The power law is the
        // gamma_dot_0 -> infinity limit of the stretched exponential (1 -
        // exp(-x^alpha) ~ x^alpha), so for power-law data the two may tie: then
        // the power law must be within 1 % of the best held-out error.
        if (t.model != "power_law")
          {
            CHECK(doc["fit"]["best_by_cv"] == t.model);
          }
        else
          {
            double best = INFINITY, own = NAN;
            for (const auto &c : doc["candidates"])
              if (c["status"] == "ok")
                {
                  best = std::min(best, c["fit"]["cv_rmse"].get<double>());
                  if (c["model"] == "power_law")
                    own = c["fit"]["cv_rmse"].get<double>();
                }
            CHECK(own <= 1.01 * best);
          }
        if (!t.form.empty())
          CHECK(doc["parameters"]["mu_max_form"] == t.form);
        // The laws' own reader takes the file (DESIGN §6 layout), and it is the
        // fitted law.
        const law::Law back = law::read_law_file(out);
        CHECK(law::model_name(back) == t.model);
        const Selection sel =
          select_bins(read_fields(path), options.selection, path);
        std::vector<double> mu, w;
        const FitData       d = fit_data(sel, o.d_mean, o.rho_p, mu, w);
        for (const auto &[name, value] : true_parameters(t, d))
          {
            if (name == "beta" || name == "gamma_dot_ref" || name == "d" ||
                name == "rho_p")
              continue;
            // One file: within 3 standard errors (99.7 %); the 95 % coverage is
            // the next section's.
            INFO(name << " = " << doc["parameters"][name] << ", truth " << value
                      << ", ci95 " << doc["uncertainty"][name]["ci95"]);
            CHECK(std::abs(doc["parameters"][name].get<double>() - value) <=
                  3 * doc["uncertainty"][name]["stderr"].get<double>());
          }
        for (const char *key : {"rmse", "aic", "cv_rmse", "n_points"})
          CHECK(doc["fit"].contains(key));
        if (t.model == "rate_independent")
          { // fitted to the flowing bins, the top of the rate range
            const auto n_flowing =
              doc["fit"]["flowing_bins"]["count"].get<std::size_t>();
            CHECK(doc["fit"]["n_points"] == n_flowing);
            CHECK(n_flowing > sel.bins.size() / 5);
            CHECK(n_flowing < sel.bins.size() / 2);
          }
        else
          {
            CHECK(doc["fit"]["n_points"] == sel.bins.size());
          }
        CHECK(doc["fit"]["rmse"].get<double>() ==
              Approx(o.mu_noise).epsilon(0.15));
        CHECK(doc["candidates"].size() == 5);
        CHECK(doc["source"]["selection"]["used"] == sel.bins.size());
        // The anisotropy's lower envelope (claim 3): the generator's
        // gamma_dot_0 and alpha.
        const auto &lb = doc["claims"]["3_lower_envelope"];
        if (t.model != "rate_independent")
          {
            INFO(lb.dump());
            CHECK(lb["parameters"]["gamma_dot_0"].get<double>() ==
                  Approx(o.a_gamma_dot_0).epsilon(0.25));
            CHECK(lb["parameters"]["alpha"].get<double>() ==
                  Approx(o.a_alpha).epsilon(0.15));
            CHECK(lb["fraction_below"].get<double>() ==
                  Approx(options.tau_lower).margin(0.01));
            // The span the envelope was fitted over holds its rate scale, and
            // the lowest anisotropy per rate class rises with the rate, as the
            // generator's envelope does.
            const auto &span = lb["strain_rate_span"];
            CHECK(span["min"].get<double>() < o.a_gamma_dot_0);
            CHECK(o.a_gamma_dot_0 < span["max"].get<double>());
            // Every moving bin falls in a class (none has fewer than 5 here).
            std::size_t in_classes = 0;
            for (const auto &c : span["envelope_shape"])
              in_classes += c["bins"].get<std::size_t>();
            CHECK(in_classes == span["moving_bins"].get<std::size_t>());
            CHECK(contains(lb["gamma_dot_0_position"].get<std::string>(),
                           "inside the range"));
            const auto &shape = span["envelope_shape"];
            REQUIRE(shape.size() >= 3);
            CHECK(shape.back()["a_lower"].get<double>() >
                  shape.front()["a_lower"].get<double>() + 0.05);
            // s_0 / d = gamma_dot_0 T
            CHECK(doc["claims"]["4_shear_path"]["from_lower_envelope"]["value"]
                    .get<double>() ==
                  Approx(lb["parameters"]["gamma_dot_0"].get<double>() * 10.0));
          }
        CHECK(
          contains(doc["claims"]["5_evolution"]["status"].get<std::string>(),
                   "missing"));
        CHECK(
          contains(log.str(),
                   "used " + std::to_string(sel.bins.size()) + " of 384 bins"));
      }
  }
  SECTION("coverage of the 95 % intervals over 30 seeds, every law")
  {
    const int seeds = 30;
    for (const Truth &t : truths())
      {
        std::map<std::string, int> covered;
        for (int s = 1; s <= seeds; ++s)
          {
            SyntheticOptions o;
            o.seed             = 100 + s;
            const FieldsData f = synthetic_fields(t.law, o);
            const Selection  sel =
              select_bins(f, SelectionOptions{}, "synthetic");
            std::vector<double> mu, w;
            const FitData       d     = fit_data(sel, o.d_mean, o.rho_p, mu, w);
            const ModelSpec     spec  = spec_of(t, d);
            const FitResult     r     = fit_least_squares(spec.problem(mu, w));
            const auto          truth = true_parameters(t, d);
            for (std::size_t j = 0; j < r.names.size(); ++j)
              {
                const double v = truth.at(r.names[j]);
                covered[r.names[j]] += r.lower[j] <= v && v <= r.upper[j];
              }
          }
        for (const auto &[name, c] : covered)
          {
            INFO(t.model << " " << t.form << ": " << name << " covered " << c
                         << " of " << seeds);
            CHECK(c >= 25); // 95 %: P(X <= 24 | n = 30) = 0.8 %
            WARN(t.model << " " << t.form << ": " << name
                         << " inside its 95 % interval in " << c << " of "
                         << seeds);
          }
      }
  }
}

TEST_CASE(
  "calibration: degenerate and corrupt fields files give named errors, exit 2",
  "[calibration]")
{
  TempDir                   dir;
  law::StretchedExponential se;
  se.mu_max.mu_max = 0.4;
  se.gamma_dot_0   = 0.05;
  se.alpha         = 0.5;
  SyntheticOptions o;
  auto             refused = [&](const FieldsData        &f,
                     const std::string       &name,
                     const std::string       &entry,
                     const std::string       &reason,
                     std::vector<std::string> extra = {}) {
    const std::string path = dir / (name + ".h5");
    write_fields(path, f);
    std::vector<std::string> args = {"calibrate",
                                     path,
                                     "-o",
                                     dir / (name + ".json")};
    args.insert(args.end(), extra.begin(), extra.end());
    const CliResult r = run_cli(args);
    INFO(name << ": " << r.err);
    CHECK(r.status == 2);
    CHECK(contains(r.err, entry));
    CHECK(contains(r.err, reason));
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1); // one line
    CHECK_FALSE(fs::exists(dir / (name + ".json"))); // nothing written
    CHECK_FALSE(fs::exists(dir / (name + ".json.tmp")));
  };
  SECTION("all bins at rest")
  {
    FieldsData f = synthetic_fields(se, o);
    for (auto &g : f.fields["strain_rate"])
      if (std::isfinite(g))
        g = 0;
    refused(f, "rest", "parameters/gamma_dot_0", "at rest");
    // ... nor the yield value of a rate-independent law: a packing at rest is
    // below it.
    refused(f,
            "rest_ri",
            "parameters/mu_max",
            "bins flow",
            {"--model", "rate_independent"});
  }
  SECTION(
    "rate_independent on creeping data: mu_max is the flowing bins' stress ratio, not the mean")
  {
    // Stretched-exponential data: mu -> 0.4 in the band, far below it where the
    // bins creep.
    const std::string path = dir / "se_for_ri.h5";
    write_fields(path, synthetic_fields(se, o));
    const CliResult r = run_cli({"calibrate",
                                 path,
                                 "-o",
                                 dir / "se_ri.json",
                                 "--model",
                                 "rate_independent"});
    INFO(r.err);
    REQUIRE(r.status == 0);
    const auto   doc = read_json(dir / "se_ri.json");
    const double threshold =
      doc["fit"]["flowing_bins"]["strain_rate_min"].get<double>();
    const Selection sel =
      select_bins(read_fields(path), SelectionOptions{}, path);
    double      flowing_sum = 0, all_sum = 0;
    std::size_t flowing = 0;
    for (const auto &b : sel.bins)
      {
        all_sum += b.mu;
        if (b.gamma_dot > threshold)
          flowing_sum += b.mu, ++flowing;
      }
    CHECK(flowing == doc["fit"]["flowing_bins"]["count"].get<std::size_t>());
    const double mu_max = doc["parameters"]["mu_max"].get<double>();
    const double at_median_p =
      mu_max + (doc["parameters"].contains("mu_max_slope") ?
                  doc["parameters"]["mu_max_slope"].get<double>() * 300 :
                  0.0);
    INFO("mu_max " << mu_max << " (form " << doc["parameters"]["mu_max_form"]
                   << "), flowing mean " << flowing_sum / flowing
                   << ", all-bins mean " << all_sum / sel.bins.size());
    // The flowing bins (gamma_dot > 0.1 x the band's ~ 5 /s, i.e. > 10
    // gamma_dot_0) sit at 0.4 (1 - exp(-sqrt(10))) = 0.383 and above; the mean
    // over all bins is ~0.29.
    CHECK(at_median_p == Approx(flowing_sum / flowing).epsilon(0.03));
    CHECK(at_median_p > 0.37);
    CHECK(all_sum / sel.bins.size() < 0.33);
  }
  SECTION("one strain rate only")
  {
    FieldsData f = synthetic_fields(se, o);
    for (auto &g : f.fields["strain_rate"])
      if (std::isfinite(g))
        g = 0.3;
    refused(f, "one_rate", "parameters/alpha", "one strain rate");
  }
  SECTION(
    "no rate dependence in the data: the stretched exponential's rate scale is named")
  {
    law::RateIndependent ri;
    ri.mu_max.mu_max = 0.3;
    refused(synthetic_fields(ri, o),
            "flat",
            "parameters/gamma_dot_0",
            "",
            {"--model", "stretched_exponential"});
    // and the lower envelope of a flat anisotropy is reported as not resolved,
    // not as numbers
    FieldsData f = synthetic_fields(ri, o);
    for (auto &a : f.fields["anisotropy"])
      if (std::isfinite(a))
        a = 0.3 + 0.01 * double((&a - f.fields["anisotropy"].data()) % 7);
    const std::string path = dir / "flat_a.h5";
    write_fields(path, f);
    std::ostringstream log;
    const auto         doc = calibrate(
      read_fields(path), TransientInput{}, CalibrationOptions{}, path, log);
    INFO(doc["claims"]["3_lower_envelope"].dump());
    CHECK(contains(doc["claims"]["3_lower_envelope"].value("status", ""),
                   "not fitted"));
    // The refusal shows why: the strain rates spanned, and a flat shape (the
    // anisotropy lies in [0.30, 0.36] by construction).
    const auto &span = doc["claims"]["3_lower_envelope"]["strain_rate_span"];
    CHECK(contains(doc["claims"]["3_lower_envelope"].value("status", ""),
                   "decades"));
    REQUIRE(span["envelope_shape"].size() >= 2);
    for (const auto &c : span["envelope_shape"])
      {
        CHECK(c["a_lower"].get<double>() >= 0.3 - 1e-12);
        CHECK(c["a_lower"].get<double>() <= 0.36 + 1e-12);
      }
  }
  SECTION("the envelope's shape: an anisotropy rising with the strain rate")
  {
    // a = 0.3 + 0.02 ln(gamma_dot / 1 /s) in every bin: the lowest anisotropy
    // of a rate class lies between the values at the class's edges, which
    // split [min, max] in equal steps of log(rate).
    law::RateIndependent ri;
    ri.mu_max.mu_max = 0.3;
    FieldsData  f    = synthetic_fields(ri, o);
    const auto &rate = f.fields["strain_rate"];
    auto       &a    = f.fields["anisotropy"];
    for (std::size_t b = 0; b < a.size(); ++b)
      if (std::isfinite(a[b]) && rate[b] > 0)
        a[b] = 0.3 + 0.02 * std::log(rate[b]);
    const std::string path = dir / "rising_a.h5";
    write_fields(path, f);
    std::ostringstream log;
    const auto         doc = calibrate(
      read_fields(path), TransientInput{}, CalibrationOptions{}, path, log);
    const auto &span = doc["claims"]["3_lower_envelope"]["strain_rate_span"];
    INFO(span.dump());
    const double lo = span["min"].get<double>(), hi = span["max"].get<double>();
    const auto  &shape = span["envelope_shape"];
    REQUIRE(shape.size() >= 3);
    const double step = std::log(hi / lo) / 8; // 8 classes: > 80 moving bins
    REQUIRE(span["moving_bins"].get<std::size_t>() >= 80);
    for (const auto &c : shape)
      {
        const double centre = std::log(c["gamma_dot"].get<double>());
        const double a_low  = c["a_lower"].get<double>();
        CHECK(a_low >= 0.3 + 0.02 * (centre - step / 2) - 1e-9);
        CHECK(a_low <= 0.3 + 0.02 * (centre + step / 2) + 1e-9);
      }
    CHECK(shape.back()["a_lower"].get<double>() >
          shape.front()["a_lower"].get<double>());
  }
  SECTION("too few bins")
  {
    SyntheticOptions small = o;
    small.n_r              = 4; // 8 bins below the surface, all selected
    small.n_z              = 3;
    refused(synthetic_fields(se, small),
            "few",
            "parameters/mu_max",
            "too few bins");
  }
  SECTION("missing datasets and wrong shapes")
  {
    FieldsData f = synthetic_fields(se, o);
    f.fields.erase("mu");
    refused(f, "no_mu", "/fields/mu", "missing");
    // A field of the wrong shape, written by hand.
    const FieldsData  good = synthetic_fields(se, o);
    const std::string path = dir / "shape.h5";
    {
      Hdf5File h(path, Hdf5File::Mode::truncate);
      h.write("/grid/r", good.r);
      h.write("/grid/z", good.z);
      for (const auto &[name, v] : good.fields)
        h.write("/fields/" + name, v, {good.n_z(), good.n_r()});
      h.write("/fields/pressure_stderr", std::vector<double>(6, 1.0), {2, 3});
      for (const char *a :
           {"R_i", "R_s", "R_o", "H", "Omega", "d_mean", "rho_p"})
        h.write_attribute(a, 1.0);
      for (const char *a : {"geometry", "coordinates", "source", "scene"})
        h.write_attribute(a, std::string("rz"));
    }
    CliResult r = run_cli({"calibrate", path, "-o", dir / "shape.json"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "/fields/pressure_stderr is not n_z x n_r"));
    // Not an HDF5 file; a file without /grid.
    std::ofstream(dir / "text.h5") << "not hdf5";
    r = run_cli({"calibrate", dir / "text.h5"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "cannot open as an HDF5 file"));
    {
      Hdf5File h(dir / "empty.h5", Hdf5File::Mode::truncate);
    }
    r = run_cli({"calibrate", dir / "empty.h5"});
    CHECK(r.status == 2);
    CHECK(contains(r.err, "missing dataset /grid/r"));
    CHECK_FALSE(fs::exists(dir / "law.json"));
  }
  SECTION(
    "the CLI: default output next to the fields, the windows reported missing")
  {
    const std::string path = dir / "fields.h5";
    write_fields(path, synthetic_fields(se, o));
    const CliResult r = run_cli({"calibrate", path});
    INFO(r.err);
    CHECK(r.status == 0);
    CHECK(
      contains(r.out,
               "evolution law: missing: the fields file has neither /windows"));
    CHECK(contains(r.out, "used "));
    CHECK(fs::exists(dir / "law.json"));
    CHECK(read_json(dir / "law.json")["parameters"]["beta"] == 0.0);
  }
  SECTION(
    "time windows in the file: beta from CVODES + Gauss-Newton, in law.json")
  {
    const std::string path = dir / "fields_windows.h5";
    write_fields(path, synthetic_fields(se, o));
    TransientData w;
    for (int k = 1; k <= 16; ++k)
      w.t.push_back(0.25 * k), w.gamma_dot.push_back(0.8);
    w.a = evolution_closed_form(w, {2.5, 0.38, 0.06});
    std::mt19937_64                  rng(5);
    std::normal_distribution<double> normal(0.0, 0.004);
    for (auto &a : w.a)
      a += normal(rng);
    w.a_stderr.assign(w.size(), 0.004);
    append_transient(path, w);
    const CliResult r = run_cli({"calibrate",
                                 path,
                                 "-o",
                                 dir / "w.json",
                                 "--model",
                                 "stretched_exponential"});
    INFO(r.err << r.out);
    REQUIRE(r.status == 0);
    const auto  doc = read_json(dir / "w.json");
    const auto &ci  = doc["uncertainty"]["beta"]["ci95"];
    INFO(doc["claims"]["5_evolution"].dump());
    CHECK(ci[0].get<double>() <= 2.5);
    CHECK(ci[1].get<double>() >= 2.5);
    CHECK(doc["parameters"]["beta"].get<double>() == Approx(2.5).epsilon(0.1));
    CHECK(
      doc["claims"]["4_shear_path"]["from_evolution"]["value"].get<double>() ==
      Approx(1 / doc["parameters"]["beta"].get<double>()));
  }
}
