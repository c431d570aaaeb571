#include "calibration/candidates.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "calibration/fit_checks.h"
#include "calibration/fit_json.h"
#include "calibration/fluidity.h"
#include "common/errors.h"

namespace shearband::calibration
{
  namespace
  {

    using nlohmann::json;

    // Weighted least squares of one spec, with its CV error.
    FitResult
    fit_spec(const ModelSpec           &spec,
             const std::vector<double> &y,
             const std::vector<double> &w,
             int                        folds,
             bool                       cv)
    {
      const FitProblem problem = spec.problem(y, w);
      FitResult        r       = fit_least_squares(problem);
      if (cv)
        r.cv_rmse = cross_validated_rmse(problem, folds);
      return r;
    }

    // stretched_exponential or rate_independent: every yield form, the best by
    // AIC. TRAIN (indices, empty = all) are the points the fit uses; the
    // held-out error is over all points either way.
    Candidate
    fit_with_forms(const std::string              &model,
                   const FitData                  &data,
                   const std::vector<double>      &y,
                   const std::vector<double>      &w,
                   int                             folds,
                   const std::vector<std::size_t> &train = {})
    {
      std::vector<bool> trainable;
      if (!train.empty())
        {
          trainable.assign(y.size(), false);
          for (const std::size_t i : train)
            trainable[i] = true;
        }
      Candidate best;
      best.model  = model;
      best.status = "";
      std::vector<std::string> failures;
      for (YieldForm form : yield_forms)
        {
          const ModelSpec spec  = model == "rate_independent" ?
                                    yield_surface_model(data, form) :
                                    stretched_exponential_model(data, form);
          json            entry = {{"form", form_name(form)}};
          try
            {
              FitResult r = fit_least_squares(spec.problem(y, w), {}, train);
              const law::Law    l   = spec.to_law(r.theta);
              const std::string bad = law_check(l);
              if (!bad.empty())
                throw NotIdentifiable(r.names[0],
                                      "the fitted law is not valid: " + bad);
              if (model == "stretched_exponential")
                check_scale(r, "gamma_dot_0", data.gamma_dot);
              if (form == YieldForm::exponential)
                check_scale(r, "p_0", data.p);
              entry["aic"]        = r.aic;
              entry["rmse"]       = r.rmse;
              entry["parameters"] = parameters_json(r);
              entry["status"]     = "ok";
              // The held-out error of this form (a form whose folds cannot be
              // fitted is not chosen while another one can be).
              try
                {
                  r.cv_rmse = cross_validated_rmse(
                    spec.problem(y, w), folds, 12345, {}, trainable);
                  entry["cv_rmse"] = r.cv_rmse;
                }
              catch (const std::exception &e)
                {
                  entry["cv_rmse"] = nullptr;
                  entry["cv_status"] =
                    std::string("cross-validation failed: ") + e.what();
                }
              const bool cv_ok      = std::isfinite(r.cv_rmse),
                         best_cv_ok = std::isfinite(best.fit.cv_rmse);
              if (best.status.empty() || (cv_ok && !best_cv_ok) ||
                  (cv_ok == best_cv_ok && r.aic < best.fit.aic))
                {
                  best.status = "ok";
                  best.form   = form_name(form);
                  best.fit    = r;
                  best.law    = l;
                }
            }
          catch (const NotIdentifiable &e)
            {
              entry["status"] = std::string("not identifiable: ") + e.what();
              failures.push_back(e.what());
            }
          catch (const FitFailed &e)
            {
              entry["status"] = std::string("failed: ") + e.what();
              // Name the parameter that ran away, if one did.
              std::string why = e.what();
              if (e.last().size() == Eigen::Index(spec.names.size()))
                {
                  FitResult last;
                  last.names = spec.names;
                  last.theta = e.last();
                  try
                    {
                      if (model == "stretched_exponential")
                        check_scale(last, "gamma_dot_0", data.gamma_dot);
                      if (form == YieldForm::exponential)
                        check_scale(last, "p_0", data.p);
                    }
                  catch (const NotIdentifiable &ni)
                    {
                      why             = ni.what();
                      entry["status"] = std::string("not identifiable: ") +
                                        why + " (" + e.what() + ")";
                    }
                }
              failures.push_back(why);
            }
          best.yield_forms.push_back(entry);
        }
      if (best.status.empty())
        {
          // Prefer a failure that names its parameter ("NAME: why").
          best.status = failures.empty() ? "failed" : failures.front();
          for (const auto &f : failures)
            if (f.find(':') != std::string::npos &&
                f.substr(0, f.find(':')).find(' ') == std::string::npos)
              {
                best.status = f;
                break;
              }
          return best;
        }
      return best;
    }

    // The flowing bins: those whose strain rate is at least FRACTION of the
    // band's (the 95th percentile of the selected bins' strain rates) and above
    // rest.
    struct FlowingBins
    {
      std::vector<std::size_t> index;
      double                   threshold = 0, band = 0, fraction = 0;
      json
      to_json(const std::string &note) const
      {
        return {{"count", index.size()},
                {"strain_rate_min", threshold},
                {"band_strain_rate", band},
                {"fraction", fraction},
                {"note", note}};
      }
      std::string
      shortfall(std::size_t total, std::size_t needed) const
      {
        std::ostringstream m;
        m << "only " << index.size() << " of " << total
          << " bins flow (strain rate > " << threshold << " 1/s = " << fraction
          << " x the band's " << band << " 1/s, and above rest): at least "
          << needed << " are needed";
        return m.str();
      }
    };

    FlowingBins
    flowing_bins(const FitData &data, double fraction, double rest)
    {
      FlowingBins         f;
      std::vector<double> rates = data.gamma_dot;
      std::sort(rates.begin(), rates.end());
      f.band =
        rates.empty() ?
          0 :
          rates[std::min(rates.size() - 1, std::size_t(0.95 * rates.size()))];
      f.fraction  = fraction;
      f.threshold = std::max(fraction * f.band, rest);
      for (std::size_t i = 0; i < data.gamma_dot.size(); ++i)
        if (data.gamma_dot[i] > f.threshold)
          f.index.push_back(i);
      return f;
    }

    // rate_independent: mu = mu_max(p) is the stress ratio of flowing material
    // (the yield value), not the mean over bins that creep below it; it is
    // fitted to the flowing bins.
    Candidate
    fit_rate_independent(const FitData             &data,
                         const std::vector<double> &y,
                         const std::vector<double> &w,
                         int                        folds,
                         double                     fraction,
                         double                     rest)
    {
      const FlowingBins flowing = flowing_bins(data, fraction, rest);
      const std::size_t needed = 6; // the 3 parameters of the exponential form,
                                    // with 3 degrees of freedom to spare
      if (flowing.index.size() < needed)
        {
          Candidate c;
          c.model  = "rate_independent";
          c.status = "mu_max: " + flowing.shortfall(data.size(), needed) +
                     " for the yield value";
          return c;
        }
      Candidate c =
        fit_with_forms("rate_independent", data, y, w, folds, flowing.index);
      c.extra["flowing_bins"] = flowing.to_json(
        "mu_max(p) is fitted to these bins only (the yield value); cv_rmse is "
        "over all selected bins");
      return c;
    }

    // nonlocal_fluidity (Henann & Kamrin 2013): mu_s, b and A together from the
    // fluidity equation at the stencil bins (calibration/fluidity.h), started
    // from the exact linear solution on a grid of mu_s. The local limit mu =
    // mu_s + b I on the flowing bins is fitted too and reported
    // ("local_limit"), but it is not the law: in a quasi-static cell the flow
    // is dominated by the nonlocal term and the local limit misreads mu_s and b
    // (calibration/README.md).
    Candidate
    fit_nonlocal(const FieldsData          &fields,
                 const Selection           &sel,
                 const FitData             &data,
                 const std::vector<double> &mu,
                 const std::vector<double> &w,
                 int                        folds,
                 double                     fraction,
                 double                     rest,
                 std::size_t                min_stencil)
    {
      Candidate c;
      c.model = "nonlocal_fluidity";
      c.weights =
        "equal (the fluidity equation per unit g; scale from the residuals)";
      const FlowingBins flowing = flowing_bins(data, fraction, rest);
      json              local   = {
                       {"law", "mu = mu_s + b I (A -> 0), fitted to the flowing bins"},
                       {"flowing_bins",
                        flowing.to_json("the local limit is fitted to these bins")}};
      try
        {
          if (flowing.index.size() < 3)
            throw NotIdentifiable("b", flowing.shortfall(data.size(), 3));
          const ModelSpec spec = local_limit_model(data);
          const FitResult r =
            fit_least_squares(spec.problem(mu, w), {}, flowing.index);
          local["parameters"]  = parameters_json(r);
          local["uncertainty"] = uncertainty_json(r);
          local["fit"]         = {{"rmse", number(r.rmse)},
                                  {"aic", number(r.aic)},
                                  {"n_points", r.n}};
          local["status"]      = "ok";
        }
      catch (const std::exception &e)
        {
          local["status"] = std::string("not fitted: ") + e.what();
        }
      c.extra["local_limit"] = local;

      const FluidityStencil stencil = fluidity_stencil(fields, sel, rest);
      try
        {
          const FluidityData &d = stencil.data;
          if (d.size() < min_stencil)
            {
              std::ostringstream m;
              m << "only " << d.size() << " of the " << stencil.candidates
                << " flowing selected bins have their four "
                << "neighbours selected and flowing (the finite-difference Laplacian of g needs them): at least "
                << min_stencil << " are needed";
              throw NotIdentifiable("A", m.str());
            }
          // x = d^2 lap g / g, the coefficient of A^2: no curvature, or no
          // spread of it, leaves A free.
          double sx = 0, sxx = 0;
          for (std::size_t i = 0; i < d.size(); ++i)
            {
              const double x = d.d * d.d * d.laplacian[i] / d.g[i];
              sx += x, sxx += x * x;
            }
          const double rms = std::sqrt(sxx / d.size()),
                       spread =
                         std::sqrt(std::max(0.0,
                                            sxx / d.size() -
                                              sx * sx / (d.size() * d.size())));
          if (!(rms > 1e-12) || !(spread > 1e-6 * rms))
            {
              std::ostringstream m;
              m << "d^2 lap g / g at the " << d.size()
                << " stencil bins has rms " << rms << " and spread " << spread
                << ": g = gamma_dot / mu shows no curvature to set the cooperativity length xi = A d / sqrt|mu - mu_s|";
              throw NotIdentifiable("A", m.str());
            }
          const ModelSpec spec  = fluidity_model(d);
          c.fit                 = fit_spec(spec,
                           std::vector<double>(d.size(), 0.0),
                           std::vector<double>(d.size(), 1.0),
                           folds,
                           true);
          c.law                 = spec.to_law(c.fit.theta);
          const std::string bad = law_check(c.law);
          if (!bad.empty())
            throw NotIdentifiable("A", "the fitted law is not valid: " + bad);
        }
      catch (const NotIdentifiable &e)
        {
          c.status = e.what();
        }
      catch (const FitFailed &e)
        {
          c.status = std::string("A: ") + e.what();
        }
      c.extra["fluidity_equation"] = {
        {"residual",
         "|mu - mu_s| (1 - g_loc / g) - A^2 d^2 lap g / g at each stencil bin (the equation xi^2 lap g "
         "= g - g_loc times |mu - mu_s| / g), equal weights; rmse, aic and cv_rmse are of this residual"},
        {"stencil_bins", stencil.data.size()},
        {"flowing_selected_bins", stencil.candidates},
        {"laplacian",
         "finite differences on the bin grid, axisymmetric (1/r) d/dr (r dg/dr) + d2g/dz2; only bins "
         "whose four neighbours are selected"},
        {"cv_comparable", false},
        {"note",
         "the residual is in the fluidity equation, not in mu: cv_rmse does not compare with the mu "
         "families', so nonlocal_fluidity is not chosen by the held-out error (only by --model)"}};
      return c;
    }

    Candidate
    fit_family(const std::string         &model,
               const FitData             &data,
               const std::vector<double> &y,
               const std::vector<double> &w,
               int                        folds)
    {
      if (model == "stretched_exponential")
        return fit_with_forms(model, data, y, w, folds);
      Candidate c;
      c.model = model;
      const ModelSpec spec =
        model == "mu_of_I" ? mu_of_I_model(data) : power_law_model(data);
      try
        {
          c.fit                 = fit_spec(spec, y, w, folds, true);
          c.law                 = spec.to_law(c.fit.theta);
          const std::string bad = law_check(c.law);
          if (!bad.empty())
            throw NotIdentifiable(c.fit.names[0],
                                  "the fitted law is not valid: " + bad);
          if (model == "mu_of_I")
            check_scale(c.fit, "I_0", data.I);
          if (model == "power_law")
            c.extra["gamma_dot_ref"] = {
              {"value", std::get<law::PowerLaw>(c.law).gamma_dot_ref},
              {"note", "fixed at the geometric mean strain rate of the bins"}};
        }
      catch (const NotIdentifiable &e)
        {
          c.status = e.what();
        }
      catch (const FitFailed &e)
        {
          c.status = e.what();
        }
      return c;
    }

  } // namespace

  std::string
  first_parameter(const std::string &model)
  {
    return model == "mu_of_I" || model == "nonlocal_fluidity" ? "mu_s" :
           model == "power_law"                               ? "mu_ref" :
                                                                "mu_max";
  }

  FitData
  fit_data(const Selection     &sel,
           double               d_mean,
           double               rho_p,
           std::vector<double> &mu,
           std::vector<double> &w)
  {
    FitData d;
    d.d     = d_mean;
    d.rho_p = rho_p;
    mu.clear();
    w.clear();
    for (const auto &b : sel.bins)
      {
        d.gamma_dot.push_back(b.gamma_dot);
        d.p.push_back(b.p);
        d.I.push_back(b.I);
        mu.push_back(b.mu);
        w.push_back(sel.mu_stderr ? 1 / (b.mu_stderr * b.mu_stderr) : 1.0);
      }
    return d;
  }

  CalibrationBins
  calibration_bins(const FieldsData         &fields,
                   const Selection          &sel,
                   const CalibrationOptions &o,
                   const std::string        &file)
  {
    const std::size_t n = sel.bins.size();
    if (n < o.min_bins)
      throw InputError(file,
                       "parameters/" + first_parameter(o.model),
                       "too few bins: " + sel.report() + "; at least " +
                         std::to_string(o.min_bins) +
                         " are needed to fit a law");
    CalibrationBins bins;
    const bool      rate_models = o.model != "rate_independent";
    bins.rest = std::isnan(o.rest_strain_rate) ? 1e-6 * std::abs(fields.Omega) :
                                                 o.rest_strain_rate;
    double      gmin = INFINITY, gmax = 0;
    std::size_t moving = 0;
    for (const auto &b : sel.bins)
      if (b.gamma_dot > bins.rest)
        ++moving, gmin = std::min(gmin, b.gamma_dot),
                  gmax = std::max(gmax, b.gamma_dot);
    if (rate_models && moving == 0)
      {
        std::ostringstream s;
        s << "all " << n
          << " selected bins are at rest (strain_rate <= " << bins.rest
          << " 1/s): the rate dependence (gamma_dot_0, alpha; I_0; n) cannot be identified";
        throw InputError(file, "parameters/gamma_dot_0", s.str());
      }
    if (rate_models && gmax - gmin <= 1e-6 * gmax)
      {
        std::ostringstream s;
        s << "all " << moving << " moving bins have one strain rate (" << gmax
          << " 1/s): the rate exponent cannot be identified";
        throw InputError(file, "parameters/alpha", s.str());
      }
    bins.rate_data = moving > 0 && gmax - gmin > 1e-6 * gmax;
    bins.data = fit_data(sel, fields.d_mean, fields.rho_p, bins.mu, bins.w);
    for (const auto &b : sel.bins)
      {
        bins.a.push_back(b.a);
        bins.a_mohr.push_back(b.a_mohr);
      }
    bins.weights =
      sel.mu_stderr ?
        "1/mu_stderr^2 (relative; scale from the residuals)" :
        "equal (no mu_stderr in the file; scale from the residuals)";
    return bins;
  }

  std::vector<Candidate>
  fit_candidates(const FieldsData         &fields,
                 const Selection          &sel,
                 const CalibrationBins    &bins,
                 const CalibrationOptions &o,
                 std::ostream             &log)
  {
    std::vector<Candidate> candidates;
    const FitData         &data = bins.data;
    for (const auto &model : law::stress_family_names())
      {
        if (!bins.rate_data && model != "rate_independent")
          {
            Candidate c;
            c.model  = model;
            c.status = "not fitted: the bins have no range of strain rates";
            candidates.push_back(c);
            continue;
          }
        if (model == "mu_of_I" && !(fields.rho_p > 0))
          {
            Candidate c;
            c.model = model;
            c.status =
              "rho_p: the fields file has no particle density (rho_p > 0), so I is unknown";
            candidates.push_back(c);
            continue;
          }
        candidates.push_back(
          model == "rate_independent" ?
            fit_rate_independent(
              data, bins.mu, bins.w, o.folds, o.flowing_fraction, bins.rest) :
            fit_family(model, data, bins.mu, bins.w, o.folds));
        const Candidate &c = candidates.back();
        if (c.ok())
          log << "shearband calibrate: " << c.model
              << (c.form.empty() ? "" : " (mu_max " + c.form + ")") << ": rmse "
              << c.fit.rmse << ", cv_rmse " << c.fit.cv_rmse << ", aic "
              << c.fit.aic << ", " << c.fit.iterations << " iterations\n";
        else
          log << "shearband calibrate: " << c.model
              << ": not fitted: " << c.status << "\n";
      }
    Candidate c;
    c.model = "nonlocal_fluidity";
    if (!bins.rate_data)
      c.status = "not fitted: the bins have no range of strain rates";
    else if (!(fields.rho_p > 0))
      c.status =
        "rho_p: the fields file has no particle density (rho_p > 0), so g_loc is unknown";
    else
      c = fit_nonlocal(fields,
                       sel,
                       data,
                       bins.mu,
                       bins.w,
                       o.folds,
                       o.flowing_fraction,
                       bins.rest,
                       o.min_stencil_bins);
    if (c.ok())
      log << "shearband calibrate: nonlocal_fluidity: mu_s " << c.fit.theta[0]
          << ", b " << c.fit.theta[1] << ", A " << c.fit.theta[2] << " from "
          << c.fit.n << " stencil bins (fluidity-equation rmse " << c.fit.rmse
          << ", cv_rmse " << c.fit.cv_rmse
          << ", not comparable with the mu families')\n";
    else
      log << "shearband calibrate: nonlocal_fluidity: not fitted: " << c.status
          << "\n";
    candidates.push_back(c);
    return candidates;
  }

  Choice
  choose_candidate(const std::vector<Candidate> &candidates,
                   const CalibrationOptions     &o,
                   const std::string            &file)
  {
    Choice      choice;
    std::string best_by_aic;
    double      best_cv = INFINITY, best_aic = INFINITY;
    for (const auto &c : candidates)
      {
        if (c.model == "nonlocal_fluidity")
          continue; // its residual is not in mu (fit.cv_comparable)
        if (c.ok() && c.fit.cv_rmse < best_cv)
          best_cv = c.fit.cv_rmse, choice.best_by_cv = c.model;
        if (c.ok() && c.fit.aic < best_aic)
          best_aic = c.fit.aic, best_by_aic = c.model;
      }
    // No candidate could be cross-validated: the lowest AIC decides (and says
    // so).
    choice.by_aic = choice.best_by_cv.empty() && !best_by_aic.empty();
    const std::string wanted = !o.model.empty() ? o.model :
                               choice.by_aic    ? best_by_aic :
                                                  choice.best_by_cv;
    for (const auto &c : candidates)
      if (c.model == wanted)
        choice.chosen = &c;
    if (!choice.chosen || !choice.chosen->ok())
      {
        // The model asked for (or every model) cannot be fitted: name its first
        // parameter.
        const Candidate &c =
          choice.chosen ? *choice.chosen : candidates.front();
        const auto        colon = c.status.find(':');
        const std::string parameter =
          colon == std::string::npos ? "" : c.status.substr(0, colon);
        throw InputError(
          file,
          "parameters/" +
            (parameter.empty() || parameter.find(' ') != std::string::npos ?
               first_parameter(o.model) :
               parameter),
          c.model + " cannot be fitted to these bins: " + c.status);
      }
    return choice;
  }

  json
  candidate_json(const Candidate &c, const std::string &weights)
  {
    json j = {{"model", c.model}, {"status", c.status}};
    if (!c.form.empty() || !c.yield_forms.empty())
      j["mu_max_form"] = c.form;
    if (!c.yield_forms.empty())
      j["yield_forms"] = c.yield_forms;
    for (const auto &[k, v] : c.extra.items())
      j[k] = v; // also when not fitted (the local limit, the stencil)
    if (!c.ok())
      return j;
    j["parameters"]  = law::parameters_to_json(c.law);
    j["uncertainty"] = uncertainty_json(c.fit);
    j["fit"]         = fit_json(c.fit, c.weights.empty() ? weights : c.weights);
    return j;
  }

} // namespace shearband::calibration
