#include "calibration/claims.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "calibration/evolution.h"
#include "calibration/fit_checks.h"
#include "calibration/fit_json.h"
#include "calibration/least_squares.h"
#include "common/errors.h"
#include "common/parameter_table.h"

namespace shearband::calibration
{
  namespace
  {

    using nlohmann::json;

    double
    median(std::vector<double> v)
    {
      if (v.empty())
        return NAN;
      std::sort(v.begin(), v.end());
      const std::size_t n = v.size();
      return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
    }

    // A quantile fit over the yield forms: the best by the check-loss AIC,
    // bootstrapped.
    struct Envelope
    {
      FitResult   fit;
      std::string form;
      json        forms = json::array();
      ModelSpec   spec;
    };

    Envelope
    upper_envelope(const FitData             &data,
                   const std::vector<double> &y,
                   double                     tau,
                   int                        bootstrap)
    {
      Envelope        best;
      QuantileOptions q;
      q.bootstrap                       = 0;
      bool                         have = false;
      FitResult                    constant, linear; // theta empty until fitted
      std::vector<Eigen::VectorXd> best_starts;
      for (YieldForm form : yield_forms)
        {
          const ModelSpec spec =
            yield_surface_model(data, form, "yield_surface");
          json entry = {{"form", form_name(form)}};
          try
            {
              q.extra_starts.clear();
              if (form == YieldForm::exponential)
                q.extra_starts = nested_yield_starts(constant, linear, data.p);
              const FitResult r = fit_quantile(
                spec.problem(y, std::vector<double>(y.size(), 1.0)), tau, q);
              if (form == YieldForm::constant)
                constant = r;
              if (form == YieldForm::linear)
                linear = r;
              check_yield_surface(spec, r);
              if (form == YieldForm::exponential)
                {
                  // mu_max + delta exp(-p / p_0) holds the constant form
                  // (delta = 0): a check loss above the constant's is a
                  // fit that stopped short, not a finding.
                  if (constant.theta.size() &&
                      r.check_loss > constant.check_loss * (1 + 1e-6))
                    throw FitFailed(
                      "not converged: the check loss " +
                      std::to_string(r.check_loss) +
                      " is above that of its special case, the constant "
                      "form (" +
                      std::to_string(constant.check_loss) + ")");
                  check_scale(r, "p_0", data.p);
                }
              entry["status"]         = "ok";
              entry["aic"]            = r.aic;
              entry["check_loss"]     = r.check_loss;
              entry["fraction_above"] = 1 - r.fraction_below;
              try
                {
                  entry["cv_check_loss"] = cross_validated_check_loss(
                    spec.problem(y, std::vector<double>(y.size(), 1.0)),
                    tau,
                    5);
                }
              catch (const std::exception &e)
                {
                  entry["cv_check_loss"] = nullptr;
                }
              entry["parameters"] = parameters_json(r);
              if (!have || r.aic < best.fit.aic)
                best.fit = r, best.form = form_name(form), best.spec = spec,
                best_starts = q.extra_starts, have = true;
            }
          catch (const FitFailed &e)
            {
              entry["status"] = std::string("failed: ") + e.what();
              if (form == YieldForm::exponential && e.last().size() == 3)
                {
                  FitResult last;
                  last.names = spec.names;
                  last.theta = e.last();
                  try
                    {
                      check_scale(last, "p_0", data.p);
                    }
                  catch (const NotIdentifiable &ni)
                    {
                      entry["status"] = std::string("not identifiable: ") +
                                        ni.what() + " (" + e.what() + ")";
                    }
                }
            }
          catch (const std::exception &e)
            {
              entry["status"] = std::string("failed: ") + e.what();
            }
          best.forms.push_back(entry);
        }
      if (!have)
        throw FitFailed(
          "upper envelope: no yield-surface form could be fitted");
      q.bootstrap    = bootstrap;
      q.extra_starts = best_starts;
      best.fit =
        fit_quantile(best.spec.problem(y, std::vector<double>(y.size(), 1.0)),
                     tau,
                     q);
      return best;
    }

    std::vector<double>
    evaluate_spec(const ModelSpec       &spec,
                  const Eigen::VectorXd &theta,
                  std::size_t            n)
    {
      std::vector<std::size_t> idx(n);
      for (std::size_t i = 0; i < n; ++i)
        idx[i] = i;
      Eigen::VectorXd f(n);
      Eigen::MatrixXd J(n, theta.size());
      spec.f(theta, idx, f, J);
      return std::vector<double>(f.data(), f.data() + n);
    }

    // A rate scale with its 95 % interval.
    struct Interval
    {
      double value = NAN, lo = NAN, hi = NAN;
    };

    // 1: the yield surface, the upper envelope of a against p, and whether it
    // is non-linear.
    json
    yield_surface_claim(const Envelope &a_env, const CalibrationOptions &o)
    {
      json   j          = {{"quantity", "anisotropy a = sigma_D / p against p"},
                           {"method",
                            "quantile regression (IRLS on the check loss), tau = " +
                              std::to_string(o.tau_upper) +
                              "; forms by the asymmetric-Laplace AIC"},
                           {"forms", a_env.forms},
                           {"chosen", a_env.form},
                           {"nonlinear", a_env.form == "exponential"},
                           {"parameters", parameters_json(a_env.fit)},
                           {"uncertainty", uncertainty_json(a_env.fit)},
                           {"interval_method", a_env.fit.interval_method}};
      double aic_linear = NAN, aic_exp = NAN;
      for (const auto &f : a_env.forms)
        {
          if (!f.contains("aic"))
            continue;
          if (f["form"] == "linear")
            aic_linear = f["aic"].get<double>();
          if (f["form"] == "exponential")
            aic_exp = f["aic"].get<double>();
        }
      j["aic_linear_minus_exponential"] = number(aic_linear - aic_exp);
      return j;
    }

    // The strain rates the moving bins span and, in log-spaced rate classes
    // of at least 5 bins, the lowest anisotropy (quantile TAU) of each: what a
    // lower envelope is fitted to, so that a refusal shows its shape and
    // whether the rate scale could lie inside the data.
    json
    strain_rate_span(const CalibrationBins &bins, double tau)
    {
      std::vector<double> g;
      for (std::size_t i = 0; i < bins.size(); ++i)
        if (bins.data.gamma_dot[i] > bins.rest)
          g.push_back(bins.data.gamma_dot[i]);
      json j = {{"moving_bins", g.size()}};
      if (g.size() < 2)
        return j;
      std::sort(g.begin(), g.end());
      const double lo = g.front(), hi = g.back();
      j["min"]          = lo;
      j["max"]          = hi;
      j["decades"]      = std::log10(hi / lo);
      const int classes = std::clamp(static_cast<int>(g.size() / 10), 1, 8);
      // Class of each moving bin from log(rate / lo), the top rate in the last.
      std::vector<std::vector<double>> a(classes);
      for (std::size_t i = 0; i < bins.size(); ++i)
        {
          const double r = bins.data.gamma_dot[i];
          if (r <= bins.rest)
            continue;
          const int c =
            hi > lo ?
              static_cast<int>(classes * std::log(r / lo) / std::log(hi / lo)) :
              0;
          a[std::clamp(c, 0, classes - 1)].push_back(bins.a[i]);
        }
      json shape = json::array();
      for (int c = 0; c < classes; ++c)
        {
          if (a[c].size() < 5) // too few for a lowest value to mean anything
            continue;
          std::sort(a[c].begin(), a[c].end());
          // The tau-quantile as the k-th smallest, k = ceil(tau n).
          const std::size_t n = a[c].size();
          const std::size_t k = std::clamp<std::size_t>(
            static_cast<std::size_t>(std::ceil(tau * n)), 1, n);
          shape.push_back(
            {{"gamma_dot", lo * std::pow(hi / lo, (c + 0.5) / classes)},
             {"a_lower", a[c][k - 1]},
             {"bins", n}});
        }
      j["envelope_shape"] = shape;
      return j;
    }

    // The strain rates spanned, in words.
    std::string
    span_text(const json &span)
    {
      if (!span.contains("min"))
        return "fewer than two moving bins";
      return approx_text(span["min"].get<double>()) + " to " +
             approx_text(span["max"].get<double>()) + " 1/s, " +
             approx_text(span["decades"].get<double>()) + " decades";
    }

    // Where a rate scale lies against the strain rates spanned, in words;
    // without a finite scale, the span alone.
    std::string
    rate_scale_position(const json &span, const char *name, double g0)
    {
      if (!span.contains("min") || !std::isfinite(g0))
        return "the moving bins span " + span_text(span);
      const std::string where =
        g0 < span["min"].get<double>() ? "below the lowest" :
        g0 > span["max"].get<double>() ? "above the highest" :
                                         "inside the range of";
      return std::string(name) + " = " + approx_text(g0) + " 1/s lies " +
             where + " strain rates of the moving bins (" + span_text(span) +
             ")";
    }

    // 3: the lower envelope of a against the strain rate, beside the rate
    // scale of the stretched-exponential mu law. GAMMA_DOT_0 receives the
    // envelope's rate scale.
    json
    lower_envelope_claim(const CalibrationBins     &bins,
                         const std::vector<double> &a_max_at,
                         const Candidate           *stretched,
                         const CalibrationOptions  &o,
                         Interval                  &gamma_dot_0)
    {
      const std::size_t n  = bins.size();
      const ModelSpec   lb = lower_bound_model(bins.data);
      QuantileOptions   q;
      q.bootstrap = o.bootstrap;
      json j      = {{"quantity", "anisotropy a against gamma_dot"},
                     {"form",
                      "a_lb = a_max [1 - exp(-(gamma_dot / gamma_dot_0)^alpha)]"},
                     {"method",
                      "quantile regression (IRLS on the check loss), tau = " +
                        std::to_string(o.tau_lower)},
                     {"strain_rate_span", strain_rate_span(bins, o.tau_lower)}};
      if (bins.rate_data)
        {
          try
            {
              const FitResult r =
                fit_quantile(lb.problem(bins.a, std::vector<double>(n, 1.0)),
                             o.tau_lower,
                             q);
              check_scale(r, "gamma_dot_0", bins.data.gamma_dot);
              j["parameters"]      = parameters_json(r);
              j["uncertainty"]     = uncertainty_json(r);
              j["interval_method"] = r.interval_method;
              j["fraction_below"]  = r.fraction_below;
              j["alpha_below_1"]   = r.upper[2] < 1;
              double mean_amax     = 0;
              for (double v : a_max_at)
                mean_amax += v / n;
              j["a_max_over_mean_yield_surface"] = r.theta[0] / mean_amax;
              gamma_dot_0 = {r.theta[1], r.lower[1], r.upper[1]};
              j["gamma_dot_0_position"] =
                rate_scale_position(j["strain_rate_span"],
                                    "gamma_dot_0",
                                    r.theta[1]);
            }
          catch (const std::exception &e)
            {
              j["status"] = std::string("not fitted: ") + e.what();
            }
        }
      else
        {
          j["status"] = "not fitted: the bins have no range of strain rates";
        }
      if (stretched)
        {
          const auto       &f = stretched->fit;
          const std::size_t k = f.names.size();
          j["mu_law"]         = {
                    {"gamma_dot_0",
                     interval_json(f.theta[k - 2], f.lower[k - 2], f.upper[k - 2])},
                    {"alpha",
                     interval_json(f.theta[k - 1], f.lower[k - 1], f.upper[k - 1])},
                    {"alpha_below_1", f.upper[k - 1] < 1}};
        }
      if (j.contains("status"))
        j["status"] =
          j["status"].get<std::string>() + "; " +
          rate_scale_position(
            j["strain_rate_span"],
            "the mu law's gamma_dot_0",
            stretched ? stretched->fit.theta[stretched->fit.names.size() - 2] :
                        NAN);
      return j;
    }

    // 4: the shear path s_0 / d = gamma_dot_0 T, from the lower envelope and
    // from the mu law (the evolution law's 1 / beta is added by seed_claims).
    json
    shear_path_claim(double           T,
                     const Interval  &lower_envelope,
                     const Candidate *stretched)
    {
      json j = {
        {"definition",
         "s_0 / d = gamma_dot_0 T: the relative displacement, in particle diameters, of two layers one "
         "diameter apart sheared at the rate gamma_dot_0 for the time T since the shear started (T = the "
         "end of the averaging window); from the evolution law: s_0 / d = 1 / beta"},
        {"T", number(T)}};
      if (std::isfinite(T))
        {
          j["from_lower_envelope"] = interval_json(lower_envelope.value * T,
                                                   lower_envelope.lo * T,
                                                   lower_envelope.hi * T);
          if (stretched)
            {
              const auto       &f = stretched->fit;
              const std::size_t k = f.names.size();
              j["from_mu_law"]    = interval_json(f.theta[k - 2] * T,
                                               f.lower[k - 2] * T,
                                               f.upper[k - 2] * T);
            }
        }
      else
        {
          j["status"] =
            "T unknown: the fields file has no averaging_end_time and no scene end time was given";
        }
      return j;
    }

    // 5: the evolution law da/dgamma = beta (a_ss - a) on the transient.
    json
    evolution_claim(const TransientInput &transient,
                    std::ostream         &log,
                    SeedClaims           &out)
    {
      json j = {
        {"law", "da/dgamma = beta (a_ss - a), dgamma = gamma_dot dt"},
        {"method",
         "CVODES (BDF, rtol 1e-10) with forward sensitivities; Gauss-Newton"},
        {"status", transient.status}};
      if (!transient.present)
        {
          log << "shearband calibrate: evolution law: " << transient.status
              << "\n";
          return j;
        }
      // The series the law is fitted to, for the report's figure of the
      // transient.
      const TransientData &data = transient.data;
      j["data"]                 = {{"time", data.t},
                                   {"strain_rate", data.gamma_dot},
                                   {"strain", data.accumulated_strain()},
                                   {"anisotropy", data.a},
                                   {"anisotropy_stderr", data.a_stderr}};
      try
        {
          const FitResult r = fit_evolution(transient.data);
          j["parameters"]   = parameters_json(r);
          j["uncertainty"]  = uncertainty_json(r);
          j["fit"] =
            fit_json(r,
                     transient.data.a_stderr.empty() ? "equal" :
                                                       "1/anisotropy_stderr^2");
          j["shear_path_d"] =
            interval_json(1 / r.theta[0],
                          1 / r.upper[0],
                          r.lower[0] > 0 ? 1 / r.lower[0] : NAN);
          out.beta = r.theta[0];
          log << "shearband calibrate: evolution law: beta " << r.theta[0]
              << " +- " << r.stderr_[0] << " from " << r.n << " windows, "
              << r.iterations << " Gauss-Newton iterations\n";
          out.evolution_fitted = true;
        }
      catch (const NotIdentifiable &e)
        {
          // The steady law stands without it: record why beta is not known.
          j["status"] =
            "not identifiable: parameters/" + e.parameter() + ": " + e.why();
          log << "shearband calibrate: evolution law: "
              << j["status"].get<std::string>() << "\n";
        }
      // Anything else (CVODES failing) is a bug, not a property of the data:
      // it stops the calibration.
      catch (const std::runtime_error &e)
        {
          throw RunError(std::string("evolution law: ") + e.what() +
                         " (a failed integration is a bug of shearband, not a "
                         "property of the windows)");
        }
      return j;
    }

  } // namespace

  // 2: the anisotropy below mu_macro(p), the upper envelope of mu against p.
  json
  anisotropy_below_mu_macro_claim(const CalibrationBins    &bins,
                                  const CalibrationOptions &o)
  {
    const std::size_t n   = bins.size();
    const Envelope mu_env = upper_envelope(bins.data, bins.mu, o.tau_upper, 0);
    const std::vector<double> mu_macro =
      evaluate_spec(mu_env.spec, mu_env.fit.theta, n);
    std::size_t above = 0, above_mohr = 0, mohr = 0;
    for (std::size_t i = 0; i < n; ++i)
      {
        above += bins.a[i] > mu_macro[i];
        if (i < bins.a_mohr.size() && std::isfinite(bins.a_mohr[i]))
          ++mohr, above_mohr += bins.a_mohr[i] > mu_macro[i];
      }
    json readings =
      json::array({{{"sigma_D", "sqrt(J_2) (ours: simple shear gives |tau|)"},
                    {"fraction_above", double(above) / n}}});
    if (mohr > 0)
      readings.push_back(
        {{"sigma_D",
          "(sigma_max - sigma_min) / 2, the Mohr-circle radius (the maximal "
          "shear stress)"},
         {"fraction_above", double(above_mohr) / mohr},
         {"n", mohr}});
    return {{"readings", readings},
            {"mu_macro",
             "the upper envelope (quantile tau = " +
               std::to_string(o.tau_upper) +
               ") of mu = |tau| / p against p, form " + mu_env.form},
            {"mu_macro_parameters", parameters_json(mu_env.fit)},
            {"bins_above", above},
            {"n", n},
            {"fraction_above", double(above) / n},
            {"reference_fraction_of_mu_above", 1 - mu_env.fit.fraction_below}};
  }

  json
  sigma_rz_claim(const Selection &sel, double blocks)
  {
    json j = {
      {"claim", "sigma_rz = 0"},
      {"definition",
       "z = sigma_rz / its standard error (the spread of the block means) in each selected bin; "
       "sigma_rz is consistent with zero when the fraction of bins with |z| above the Student t "
       "97.5 % quantile (nu = blocks - 1 degrees of freedom) is at most the binomial 95 % upper "
       "bound of 5 %, and the mean z within 0 +- 1.96 sqrt(nu / (nu - 2) / n) (the spread of a t "
       "variable; not tested for nu <= 2, where it has none); both as for independent bins: "
       "neighbouring bins are correlated, which widens both"},
      {"magnitude",
       "ratio: median |sigma_rz| / median sqrt(sigma_rphi^2 + sigma_phiz^2), the size against the "
       "shear stresses, not a test"}};
    std::vector<double> rz, tau, z;
    for (const auto &b : sel.bins)
      if (std::isfinite(b.sigma_rz) && std::isfinite(b.tau))
        {
          rz.push_back(std::abs(b.sigma_rz)), tau.push_back(b.tau);
          if (b.sigma_rz_stderr > 0)
            z.push_back(b.sigma_rz / b.sigma_rz_stderr);
        }
    if (rz.empty())
      {
        j["status"] = "the fields file has no sigma_rz, sigma_rphi, sigma_phiz";
        return j;
      }
    j["ratio"] = number(median(rz) / median(tau));
    j["n"]     = rz.size();
    if (!(blocks >= 2) || z.size() < 2)
      {
        j["status"] =
          "not tested: " +
          std::string(
            !(blocks >= 2) ?
              "fewer than 2 blocks in the fields file (no standard errors)" :
              "fewer than 2 bins have sigma_rz_stderr > 0 (fields from an older shearband?)");
        return j;
      }
    const double        t      = student_t_quantile(0.975, blocks - 1);
    const std::size_t   n      = z.size();
    std::size_t         beyond = 0;
    double              sum = 0, sum2 = 0;
    std::vector<double> abs_z;
    for (const double v : z)
      {
        beyond += std::abs(v) > t;
        sum += v, sum2 += v * v;
        abs_z.push_back(std::abs(v));
      }
    const double fraction = double(beyond) / n,
                 half     = 1.96 * std::sqrt(0.05 * 0.95 / n);
    // A t variable of nu degrees of freedom has the variance nu / (nu - 2).
    const double nu     = blocks - 1;
    const double mean_z = sum / n,
                 mean_band =
                   nu > 2 ? 1.96 * std::sqrt(nu / (nu - 2) / double(n)) : NAN;
    const bool consistent =
      fraction <= 0.05 + half && !(std::abs(mean_z) > mean_band);
    j["blocks"]               = blocks;
    j["tested_bins"]          = n;
    j["threshold_abs_z"]      = t;
    j["fraction_beyond"]      = fraction;
    j["expected_fraction"]    = 0.05;
    j["expected_range"]       = {std::max(0.0, 0.05 - half), 0.05 + half};
    j["mean_z"]               = mean_z;
    j["mean_z_range"]         = {number(-mean_band), number(mean_band)};
    j["rms_z"]                = std::sqrt(sum2 / n);
    j["median_abs_z"]         = median(abs_z);
    j["consistent_with_zero"] = consistent;
    j["status"]               = "ok";
    return j;
  }

  namespace
  {

    // One claim's row: the seed's statement, what we measured, its value and
    // 95 % interval, and whether it holds (null: not measured, WHY says why).
    json
    verdict(const std::string &seed,
            const std::string &measure,
            const json        &value,
            const json        &ci95,
            const json        &holds,
            const std::string &why)
    {
      return {{"seed", seed},
              {"measure", measure},
              {"value", value},
              {"ci95", ci95},
              {"holds", holds},
              {"why", why}};
    }

    std::string
    status_of(const json &claim)
    {
      return claim.value("status", std::string("not measured"));
    }

    // The rows of the six claims, from their entries.
    void
    add_verdicts(json &claims)
    {
      const json null;
      {
        json       &c = claims["1_yield_surface"];
        std::string why =
          "form chosen by AIC: " + c.value("chosen", std::string("-"));
        if (c.contains("forms"))
          for (const auto &f : c["forms"])
            if (f.value("form", std::string()) == "exponential" &&
                !f.contains("aic"))
              why += "; the exponential form: " + status_of(f);
        // An AIC difference below 2 gives both forms substantial support
        // (Burnham and Anderson): no decision either way.
        const json difference = c.value("aic_linear_minus_exponential", null);
        json       holds      = c.value("nonlinear", false);
        if (difference.is_number() && std::abs(difference.get<double>()) < 2)
          {
            holds = null;
            why += "; an AIC difference below 2 does not distinguish the "
                   "forms";
          }
        c["verdict"] = verdict(
          "the maximal stress ratio a_max(p) depends on p non-linearly",
          "AIC(linear) - AIC(exponential) of the upper envelope of a(p)",
          difference,
          null,
          holds,
          why);
      }
      {
        json        &c   = claims["2_anisotropy_below_mu_macro"];
        const double ref = c.value("reference_fraction_of_mu_above", NAN);
        const double f   = c.value("fraction_above", NAN);
        std::string  mohr_text;
        if (c.contains("readings") && c["readings"].size() > 1)
          mohr_text =
            "; with sigma_D the Mohr-circle radius: " +
            approx_text(c["readings"][1]["fraction_above"].get<double>());
        c["verdict"] = verdict(
          "the anisotropy a = sigma_D / p is always below mu_macro",
          "fraction of bins with a above mu_macro(p), the 95 % envelope of mu",
          number(f),
          null,
          std::isfinite(f) ? json(f <= ref) : null,
          "holds when no more bins are above it than mu's own points (" +
            approx_text(ref) + ")" + mohr_text +
            ". Both sigma_D are >= |tau| in every bin, so a >= mu bin by bin "
            "and the fraction is at least mu's own: with mu_macro the envelope "
            "of mu the claim cannot hold; the seed's mu_macro (and sigma_D) "
            "are not defined in the text we have");
      }
      {
        json &c = claims["3_lower_envelope"];
        if (c.contains("parameters"))
          c["verdict"] = verdict(
            "the lower bound of a rises with the strain rate as a stretched "
            "exponential, alpha < 1",
            "alpha of the lower envelope a_lb(gamma_dot) (quantile 0.05)",
            c["parameters"].value("alpha", null),
            c["uncertainty"].contains("alpha") ?
              c["uncertainty"]["alpha"].value("ci95", null) :
              null,
            c.value("alpha_below_1", false),
            "holds when the 95 % interval of alpha lies below 1");
        else
          c["verdict"] = verdict(
            "the lower bound of a rises with the strain rate as a stretched "
            "exponential, alpha < 1",
            "alpha of the lower envelope a_lb(gamma_dot) (quantile 0.05)",
            null,
            null,
            null,
            status_of(c));
      }
      {
        json             &c    = claims["4_shear_path"];
        const char *const from = c.contains("from_evolution") ?
                                   "from_evolution" :
                                   "from_lower_envelope";
        if (c.contains(from) && c[from]["value"].is_number())
          {
            const json &ci = c[from]["ci95"];
            const bool  has =
              ci.is_array() && ci[0].is_number() && ci[1].is_number();
            c["verdict"] = verdict(
              "the rate gamma_dot_0 corresponds to a shear path of about one "
              "particle diameter",
              std::string("s_0 / d ") +
                (std::string(from) == "from_evolution" ?
                   "= 1 / beta (the evolution law)" :
                   "= gamma_dot_0 T (the lower envelope)"),
              c[from]["value"],
              ci,
              has ? json(ci[0].get<double>() <= 1 && 1 <= ci[1].get<double>()) :
                    null,
              "holds when the 95 % interval contains 1");
          }
        else
          c["verdict"] = verdict(
            "the rate gamma_dot_0 corresponds to a shear path of about one "
            "particle diameter",
            "s_0 / d",
            null,
            null,
            null,
            status_of(c) + " (" + status_of(claims["3_lower_envelope"]) + ")");
      }
      {
        json      &c  = claims["5_evolution"];
        const bool ok = c.contains("parameters");
        c["verdict"]  = verdict(
          "the deviatoric stress evolves along the strain path, da/dgamma = "
           "beta (a_ss - a)",
          "beta from the start-up windows (CVODES, Gauss-Newton)",
          ok ? c["parameters"].value("beta", null) : null,
          ok ? c["uncertainty"]["beta"].value("ci95", null) : null,
          ok ? json(true) : null,
          ok ? "identified within a factor 10 (95 %)" : status_of(c));
      }
      {
        json      &c      = claims["6_sigma_rz"];
        const bool tested = c.contains("consistent_with_zero");
        c["verdict"]      = verdict(
          "sigma_rz is approximately 0",
          "fraction of bins with |sigma_rz| above t_97.5 standard errors",
          tested ? c["fraction_beyond"] : null,
          tested ? c["expected_range"] : null,
          tested ? c["consistent_with_zero"] : null,
          tested ? "holds when sigma_rz is consistent with zero: the fraction "
                        "in the range expected for zero (shown as the interval), "
                        "the mean z near 0" :
                        status_of(c));
      }
    }

  } // namespace

  void
  add_claim_verdicts(json &claims)
  {
    add_verdicts(claims);
  }

  SeedClaims
  seed_claims(const FieldsData             &fields,
              const Selection              &sel,
              const CalibrationBins        &bins,
              const std::vector<Candidate> &candidates,
              const TransientInput         &transient,
              const CalibrationOptions     &o,
              std::ostream                 &log)
  {
    SeedClaims     out;
    json          &claims = out.claims;
    const Envelope a_env =
      upper_envelope(bins.data, bins.a, o.tau_upper, o.bootstrap);
    claims["1_yield_surface"] = yield_surface_claim(a_env, o);
    const std::vector<double> a_max_at =
      evaluate_spec(a_env.spec, a_env.fit.theta, bins.size());
    claims["2_anisotropy_below_mu_macro"] =
      anisotropy_below_mu_macro_claim(bins, o);
    const Candidate *stretched = nullptr;
    for (const auto &c : candidates)
      if (c.model == "stretched_exponential" && c.ok())
        stretched = &c;
    Interval lower_envelope;
    claims["3_lower_envelope"] =
      lower_envelope_claim(bins, a_max_at, stretched, o, lower_envelope);
    claims["4_shear_path"] =
      shear_path_claim(o.shearing_time, lower_envelope, stretched);
    claims["5_evolution"] = evolution_claim(transient, log, out);
    if (out.evolution_fitted)
      claims["4_shear_path"]["from_evolution"] =
        claims["5_evolution"]["shear_path_d"];
    claims["6_sigma_rz"] = sigma_rz_claim(
      sel, fields.numbers.count("blocks") ? fields.numbers.at("blocks") : NAN);
    add_claim_verdicts(claims);
    return out;
  }

} // namespace shearband::calibration
