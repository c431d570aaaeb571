#include "flowfit/flow_calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <ostream>
#include <sstream>

#include "calibration/least_squares.h"
#include "calibration/selection.h"
#include "common/errors.h"

namespace shearband::flowfit
{

  using calibration::FitResult;
  using nlohmann::json;

  namespace
  {

    constexpr double nan = std::numeric_limits<double>::quiet_NaN();

    json
    number(double x)
    {
      return std::isfinite(x) ? json(x) : json(nullptr);
    }

    double
    percentile(std::vector<double> v, double q)
    {
      if (v.empty())
        return nan;
      std::sort(v.begin(), v.end());
      return v[std::min(v.size() - 1, std::size_t(q * v.size()))];
    }

    // The law the calibration would write for THETA, or an exception when
    // law.json's reader would refuse it (mu_2 < mu_s, ...): a trial the least
    // squares must not accept.
    law::Law
    law_at(const law::Law                    &start,
           const std::vector<law::Parameter> &ks,
           const Eigen::VectorXd             &theta)
    {
      law::Law l = start;
      for (std::size_t j = 0; j < ks.size(); ++j)
        law::set_parameter(l, ks[j], theta[j]);
      json p = law::parameters_to_json(l);
      law::law_from_json({{"model", law::model_name(l)}, {"parameters", p}},
                         "flow calibration trial");
      return l;
    }

    const json *
    stress_candidate(const json &stress, const std::string &model)
    {
      for (const auto &c : stress.at("candidates"))
        if (c.value("model", "") == model)
          return &c;
      return nullptr;
    }

    double
    stderr_of(const json &uncertainty, const std::string &name)
    {
      if (!uncertainty.contains(name) ||
          !uncertainty[name].contains("stderr") ||
          !uncertainty[name]["stderr"].is_number())
        return nan;
      return uncertainty[name]["stderr"].get<double>();
    }

    json
    interval(double value, double stderr_, double t)
    {
      return {{"stderr", number(stderr_)},
              {"ci95",
               {number(value - t * stderr_), number(value + t * stderr_)}}};
    }

    // The flow's parameters are fitted on log theta, and their linearised
    // interval is symmetric there: theta exp(+-t stderr / theta), which stays >
    // 0 (stderr is that of theta itself).
    json
    log_interval(double value, double stderr_, double t)
    {
      const double f = std::exp(t * stderr_ / value);
      return {{"stderr", number(stderr_)},
              {"ci95", {number(value / f), number(value * f)}},
              {"scale", "log"}};
    }

  } // namespace

  FlowData
  flow_data(const FieldsData             &fields,
            const calibration::Selection &selection,
            double                        stderr_floor,
            const std::string            &file,
            const std::string            &parameter)
  {
    if (!fields.fields.count("omega_over_Omega"))
      throw InputError(
        file,
        "/fields/omega_over_Omega",
        "missing: the flow calibration fits the DEM's omega/Omega");
    const bool have_stderr = fields.fields.count("omega_over_Omega_stderr") > 0;
    FlowData   d;
    d.stderr_floor = stderr_floor;
    for (const auto &b : selection.bins)
      {
        const double w = fields.at("omega_over_Omega", b.iz, b.ir);
        if (!std::isfinite(w))
          continue;
        double s =
          have_stderr ? fields.at("omega_over_Omega_stderr", b.iz, b.ir) : nan;
        if (!(s >= stderr_floor))
          s = stderr_floor, ++d.floored;
        d.r.push_back(b.r);
        d.z.push_back(b.z);
        d.omega_over_Omega.push_back(w);
        d.sigma.push_back(s);
      }
    if (d.size() < 10)
      throw InputError(
        file,
        "parameters/" + parameter,
        "only " + std::to_string(d.size()) +
          " selected bins have omega/Omega: at least 10 are needed");
    const auto [lo, hi] =
      std::minmax_element(d.omega_over_Omega.begin(), d.omega_over_Omega.end());
    if (*hi - *lo < 0.1)
      {
        std::ostringstream m;
        m << "omega/Omega at the " << d.size() << " selected bins spans only ["
          << *lo << ", " << *hi
          << "]: no shear band (everything at rest or everything turning), so the flow cannot set it";
        throw InputError(file, "parameters/" + parameter, m.str());
      }
    return d;
  }

  FlowCandidate
  fit_flow(const continuum::ProblemData           &problem,
           const law::Law                         &start,
           const std::vector<FreeParameter>       &parameters,
           const std::vector<std::vector<double>> &starts,
           const FlowData                         &data,
           const FlowFitOptions                   &options,
           std::ostream                           &log)
  {
    const auto    t0 = std::chrono::steady_clock::now();
    FlowCandidate c;
    c.model = law::model_name(start);
    std::vector<std::string> free;
    for (const auto &f : parameters)
      free.push_back(f.name);
    c.free                   = free;
    c.law                    = start;
    continuum::ProblemData p = problem;
    p.adaptive_cycles =
      0; // the objective must not change its mesh between iterations
    p.verbose = false;
    std::vector<law::Parameter> ks;
    for (const auto &name : free)
      ks.push_back(law::parameter_of(start, name));
    const double Omega = p.Omega;

    std::unique_ptr<continuum::Solver> solver;
    // The grid's points may be far apart (a solve from scratch when the warm
    // start fails); the least squares' trials are near the last point, and a
    // failed one is a shorter step.
    bool      from_scratch = true;
    const int budget       = 3 * options.max_iterations + int(starts.size());
    calibration::ModelFunction model = [&](const Eigen::VectorXd &theta,
                                           const std::vector<std::size_t> &idx,
                                           Eigen::VectorXd                &f,
                                           Eigen::MatrixXd                &J) {
      if (c.fe_solves >= budget)
        throw calibration::FitFailed("the budget of " + std::to_string(budget) +
                                     " finite-element solves is spent");
      try
        {
          for (std::size_t j = 0; j < ks.size(); ++j)
            if (!(theta[j] >= parameters[j].lower &&
                  theta[j] <= parameters[j].upper))
              throw std::domain_error("outside the bounds");
          const law::Law l = law_at(start, ks, theta);
          ++c.fe_solves; // every attempt counts, the failed ones too
          if (!solver)
            {
              solver = std::make_unique<continuum::Solver>(p, l);
              solver->run();
            }
          else
            {
              solver->resolve(l, from_scratch);
            }
          const continuum::Solver::PointSensitivities s =
            solver->sensitivities(ks, data.r, data.z);
          for (std::size_t i = 0; i < idx.size(); ++i)
            {
              f[i] = s.omega[idx[i]] / Omega;
              for (std::size_t j = 0; j < ks.size(); ++j)
                J(i, j) = s.d_omega[j][idx[i]] / Omega;
            }
        }
      catch (const std::exception &)
        {
          // A law the solver cannot solve (or law.json would refuse): an
          // infinite cost. A solver that failed from scratch is rebuilt for the
          // next trial; a failed warm start kept its last solution.
          f.setConstant(nan);
          J.setZero();
          if (from_scratch)
            solver.reset();
        }
    };
    calibration::FitProblem problem_ls;
    problem_ls.names = free;
    problem_ls.positive.assign(free.size(), true);
    problem_ls.y = data.omega_over_Omega;
    for (const double s : data.sigma)
      problem_ls.weight.push_back(1.0 / (s * s));
    problem_ls.model = model;

    // The start: the best point of the grid (a solve each).
    std::vector<std::size_t> all(data.size());
    for (std::size_t i = 0; i < all.size(); ++i)
      all[i] = i;
    double          best_cost = INFINITY;
    Eigen::VectorXd best;
    for (const auto &row : starts)
      {
        Eigen::VectorXd theta(row.size()), f(all.size());
        for (std::size_t j = 0; j < row.size(); ++j)
          theta[j] = row[j];
        Eigen::MatrixXd J(all.size(), ks.size());
        model(theta, all, f, J);
        double cost = 0;
        for (std::size_t i = 0; i < all.size(); ++i)
          cost +=
            problem_ls.weight[i] * std::pow(data.omega_over_Omega[i] - f[i], 2);
        if (std::isfinite(cost) && cost < best_cost)
          best_cost = cost, best = theta;
      }
    if (!std::isfinite(best_cost))
      {
        c.status = free.front() + ": the solver converged at none of the " +
                   std::to_string(starts.size()) + " start values";
      }
    else
      {
        problem_ls.start = best;
        from_scratch     = false;
        calibration::FitOptions fo;
        fo.max_iterations = options.max_iterations;
        fo.step_tolerance =
          1e-6; // relative, on log theta: far below the intervals
        fo.cost_tolerance = 1e-10;
        try
          {
            c.fit  = calibration::fit_least_squares(problem_ls, fo);
            c.law  = law_at(start, ks, c.fit.theta);
            c.chi2 = c.fit.rss_weighted;
            c.rms  = c.fit.rmse;
            for (std::size_t j = 0; j < ks.size(); ++j)
              {
                const FreeParameter &f = parameters[j];
                const double         v = c.fit.theta[j];
                std::ostringstream   m;
                if (v > f.upper / f.margin)
                  m << f.name << ": the fit runs to " << v << " (bound "
                    << f.upper << "): " << f.at_upper;
                if (v < f.margin * f.lower)
                  m << f.name << ": the fit runs to " << v << " (bound "
                    << f.lower << "): " << f.at_lower;
                if (!m.str().empty())
                  {
                    c.status   = m.str();
                    c.at_bound = int(j);
                    c.bound    = v > f.upper / f.margin ? f.upper : f.lower;
                    break;
                  }
              }
          }
        catch (const calibration::NotIdentifiable &e)
          {
            c.status = e.what();
          }
        catch (const calibration::FitFailed &e)
          {
            // A fit that did not converge because it slides towards a limit law
            // says which; otherwise the status gives the last iterate.
            const Eigen::VectorXd &last = e.last();
            std::ostringstream     m;
            m << free.front() << ": " << e.what() << " (last";
            for (std::size_t j = 0; j < std::size_t(last.size()); ++j)
              m << " " << free[j] << " = " << last[j];
            m << ")";
            for (std::size_t j = 0; j < std::size_t(last.size()); ++j)
              {
                const FreeParameter &f    = parameters[j];
                const bool           high = last[j] > f.upper / f.margin;
                if (high || last[j] < f.margin * f.lower)
                  {
                    m.str("");
                    m << f.name << ": the fit runs towards "
                      << (high ? f.upper : f.lower) << " (last " << last[j]
                      << ", " << e.what()
                      << "): " << (high ? f.at_upper : f.at_lower);
                    c.at_bound = int(j);
                    c.bound    = high ? f.upper : f.lower;
                    break;
                  }
              }
            c.status = m.str();
          }
      }
    c.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
        .count();
    log << "shearband calibrate --flow: " << c.model << ": ";
    if (c.ok())
      {
        for (std::size_t j = 0; j < free.size(); ++j)
          log << free[j] << " " << c.fit.theta[j] << " [" << c.fit.lower[j]
              << ", " << c.fit.upper[j] << "], ";
        log << "omega/Omega rms " << c.rms << ", chi2 " << c.chi2 << ", aic "
            << c.fit.aic << ", " << c.fit.iterations << " iterations, ";
      }
    else
      {
        log << "not fitted: " << c.status << "; ";
      }
    log << c.fe_solves << " FE solves, " << c.seconds << " s" << std::endl;
    return c;
  }

  FlowCandidate
  fit_flow_or_limit(const continuum::ProblemData           &problem,
                    const law::Law                         &start,
                    const std::vector<FreeParameter>       &free,
                    const std::vector<std::vector<double>> &starts,
                    const FlowData                         &data,
                    const FlowFitOptions                   &options,
                    std::ostream                           &log)
  {
    FlowCandidate first =
      fit_flow(problem, start, free, starts, data, options, log);
    if (first.ok() || first.at_bound < 0 || free.size() < 2)
      return first;
    const std::size_t    j        = std::size_t(first.at_bound);
    const FreeParameter &limit    = free[j];
    const bool           upper    = first.bound == limit.upper;
    law::Law             at_limit = start;
    law::set_parameter(at_limit,
                       law::parameter_of(start, limit.name),
                       first.bound);
    std::vector<FreeParameter> rest;
    for (std::size_t k = 0; k < free.size(); ++k)
      if (k != j)
        rest.push_back(free[k]);
    std::vector<std::vector<double>> rest_starts;
    for (const auto &row : starts)
      {
        std::vector<double> r;
        for (std::size_t k = 0; k < row.size(); ++k)
          if (k != j)
            r.push_back(row[k]);
        if (std::find(rest_starts.begin(), rest_starts.end(), r) ==
            rest_starts.end())
          rest_starts.push_back(r);
      }
    log << "shearband calibrate --flow: " << first.model
        << ": refitting as the limit law, " << limit.name << " = "
        << first.bound << " (" << (upper ? limit.at_upper : limit.at_lower)
        << ")\n";
    FlowCandidate second =
      fit_flow(problem, at_limit, rest, rest_starts, data, options, log);
    second.fe_solves += first.fe_solves;
    second.seconds += first.seconds;
    if (!second.ok())
      {
        first.fe_solves = second.fe_solves, first.seconds = second.seconds;
        first.status += "; as the limit law " + limit.name + " = " +
                        std::to_string(first.bound) + ": " + second.status;
        return first;
      }
    second.limit = {
      {"parameter", limit.name},
      {"value", first.bound},
      {"bound", upper ? "upper" : "lower"},
      {"law", upper ? limit.at_upper : limit.at_lower},
      {"why", first.status},
      {"note",
       "the other parameters' intervals are conditional on this value"}};
    return second;
  }

  namespace
  {

    // The stress-data pieces a flow family needs, from the bin calibration's
    // document.
    struct StressInputs
    {
      json
        yield_surface; // rate_independent's mu_max(p) parameters (empty: none)
      json   yield_uncertainty;
      double mu_s         = nan,
             mu_s_stderr  = nan; // the yield value: the local limit mu_s + b I
      double      b_local = nan;
      double      band_rate = nan, band_I = nan, geometric_rate = nan;
      std::string why_no_yield_surface, why_no_mu_s;
    };

    StressInputs
    stress_inputs(const json                   &stress,
                  const calibration::Selection &sel,
                  double                        rest)
    {
      StressInputs s;
      const json  *ri = stress_candidate(stress, "rate_independent");
      if (ri && ri->value("status", "") == "ok")
        {
          s.yield_surface     = ri->at("parameters");
          s.yield_uncertainty = ri->at("uncertainty");
        }
      else
        {
          s.why_no_yield_surface =
            ri ? ri->value("status", "") : "no rate_independent candidate";
        }
      const json *nl = stress_candidate(stress, "nonlocal_fluidity");
      if (nl && nl->contains("local_limit") &&
          nl->at("local_limit").value("status", "") == "ok")
        {
          const json &l = nl->at("local_limit");
          s.mu_s        = l["parameters"]["mu_s"].get<double>();
          s.b_local     = l["parameters"]["b"].get<double>();
          s.mu_s_stderr = stderr_of(l["uncertainty"], "mu_s");
        }
      else
        {
          s.why_no_mu_s = nl && nl->contains("local_limit") ?
                            nl->at("local_limit").value("status", "") :
                            "no local limit in the stress calibration";
        }
      std::vector<double> rates, I;
      double              log_sum = 0;
      for (const auto &b : sel.bins)
        if (b.gamma_dot > rest)
          rates.push_back(b.gamma_dot), I.push_back(b.I),
            log_sum += std::log(b.gamma_dot);
      s.band_rate      = percentile(rates, 0.95);
      s.band_I         = percentile(I, 0.95);
      s.geometric_rate = rates.empty() ? nan : std::exp(log_sum / rates.size());
      return s;
    }

    // mu_ref of the power law at a given n from the stresses: weighted least
    // squares of mu = mu_ref x^n (x = gamma_dot / gamma_dot_ref) over the
    // moving bins, linear in mu_ref.
    std::pair<double, double>
    power_law_level(const calibration::Selection &sel,
                    double                        gamma_dot_ref,
                    double                        n,
                    double                        rest)
    {
      double                                 sxy = 0, sxx = 0, m = 0;
      std::vector<std::pair<double, double>> points; // (x^n, mu), weight
      std::vector<double>                    weights;
      for (const auto &b : sel.bins)
        {
          if (!(b.gamma_dot > rest))
            continue;
          const double x = std::pow(b.gamma_dot / gamma_dot_ref, n),
                       w =
                         sel.mu_stderr ? 1 / (b.mu_stderr * b.mu_stderr) : 1.0;
          sxy += w * x * b.mu, sxx += w * x * x, ++m;
          points.emplace_back(x, b.mu);
          weights.push_back(w);
        }
      const double mu_ref = sxy / sxx;
      double       rss    = 0;
      for (std::size_t i = 0; i < points.size(); ++i)
        rss +=
          weights[i] * std::pow(points[i].second - mu_ref * points[i].first, 2);
      return {mu_ref, m > 1 ? std::sqrt(rss / (m - 1) / sxx) : nan};
    }

  } // namespace

  json
  calibrate_flow(const FieldsData                      &fields,
                 const calibration::TransientInput     &transient,
                 const calibration::CalibrationOptions &stress_options,
                 const continuum::ProblemData          &problem,
                 const FlowFitOptions                  &options,
                 const std::string                     &model,
                 const std::string                     &file,
                 std::ostream                          &log)
  {
    const auto families = law::flow_family_names();
    if (!model.empty() &&
        std::find(families.begin(), families.end(), model) == families.end())
      throw InputError(
        file,
        "--model",
        "'" + model +
          "' is not fitted on the flow; allowed with --flow: stretched_exponential, mu_of_I, "
          "power_law, nonlocal_fluidity (rate_independent has no rate, so its band width "
          "is set by the mesh, not by the flow)");
    calibration::CalibrationOptions so = stress_options;
    so.model                           = "";
    const json stress =
      calibration::calibrate(fields, transient, so, file, log);
    const calibration::Selection sel =
      calibration::select_bins(fields, so.selection, file);
    const std::string first = model.empty()                ? "gamma_dot_0" :
                              model == "power_law"         ? "n" :
                              model == "mu_of_I"           ? "mu_2" :
                              model == "nonlocal_fluidity" ? "A" :
                                                             "gamma_dot_0";
    const FlowData    data =
      flow_data(fields, sel, options.stderr_floor, file, first);
    const double       rest = std::isnan(so.rest_strain_rate) ?
                                1e-6 * std::abs(fields.Omega) :
                                so.rest_strain_rate;
    const StressInputs in   = stress_inputs(stress, sel, rest);
    log << "shearband calibrate --flow: " << data.size() << " bins ("
        << data.floored << " with the standard error of omega/Omega raised to "
        << data.stderr_floor << "), mesh Q" << problem.degree << " with "
        << problem.refinements << " refinements\n";

    std::vector<FlowCandidate> candidates;
    for (const auto &family : families)
      {
        if (!model.empty() && family != model)
          continue;
        FlowCandidate c;
        c.model = family;
        law::Law                         start;
        std::vector<FreeParameter>       free;
        std::vector<std::vector<double>> starts;
        const double                     t_mu = 1.96;
        if (family == "stretched_exponential")
          {
            if (in.yield_surface.is_null())
              {
                c.status = "mu_max: no yield surface from the stress data (" +
                           in.why_no_yield_surface + ")";
                candidates.push_back(c);
                continue;
              }
            json p           = in.yield_surface;
            p["gamma_dot_0"] = in.band_rate;
            p["alpha"]       = 0.5;
            p["beta"]        = 0.0;
            start =
              law::law_from_json({{"model", family}, {"parameters", p}}, file);
            free = {
              {"gamma_dot_0",
               1e-4 * in.band_rate,
               1e3 * in.band_rate,
               "the rate-independent limit (gamma_dot_0 far below the measured rates)",
               "the power-law limit mu_max (gamma_dot / gamma_dot_0)^alpha (gamma_dot_0 far above the measured rates)"},
              {"alpha",
               0.01,
               20,
               "the rate-independent limit",
               "a step in the rate"}};
            for (const double g : {0.03, 0.3, 3.0})
              for (const double a : {0.3, 1.0})
                starts.push_back({g * in.band_rate, a});
            c.fixed["mu_max(p)"] = {
              {"from",
               "the yield surface: rate_independent fitted to the flowing bins' stresses"},
              {"parameters", in.yield_surface},
              {"uncertainty", in.yield_uncertainty}};
          }
        else if (family == "power_law")
          {
            start  = law::PowerLaw{0.1, in.geometric_rate, 0.2};
            free   = {{"n",
                       1e-3,
                       5,
                       "the rate-independent limit",
                       "a rate exponent no granular flow shows"}};
            starts = {{0.05}, {0.15}, {0.4}};
          }
        else
          {
            if (!std::isfinite(in.mu_s))
              {
                c.status = "mu_s: no yield value from the stress data (" +
                           in.why_no_mu_s + ")";
                candidates.push_back(c);
                continue;
              }
            if (family == "mu_of_I")
              {
                start = law::MuOfI{
                  in.mu_s, 2 * in.mu_s, in.band_I, fields.d_mean, fields.rho_p};
                free = {
                  {"mu_2",
                   1.0001 * in.mu_s,
                   100 * in.mu_s,
                   "mu_2 = mu_s: no rate dependence",
                   "no finite mu_2",
                   1.01},
                  {"I_0",
                   1e-4 * in.band_I,
                   1e3 * in.band_I,
                   "the rate-independent limit mu_2",
                   "the local limit mu_s + (mu_2 - mu_s) I / I_0 (I_0 far above the measured I: only (mu_2 - mu_s) / I_0 "
                   "is resolved)"}};
                for (const double m2 : {1.5, 3.0})
                  for (const double i0 : {0.1, 1.0, 10.0})
                    starts.push_back({m2 * in.mu_s, i0 * in.band_I});
              }
            else
              {
                // Below b = 0.01 mu_s / I_band the local rate term b I is under
                // 1 % of mu_s at the band's I: the flow cannot tell it from b
                // -> 0, whose limit law is stiff for the solver.
                const double b_low = std::isfinite(in.band_I) && in.band_I > 0 ?
                                       0.01 * in.mu_s / in.band_I :
                                       1e-3;
                start              = law::NonlocalFluidity{in.mu_s,
                                              std::max(1.0, 3 * b_low),
                                              0.5,
                                              fields.d_mean,
                                              fields.rho_p};
                free               = {
                                {"b",
                                 b_low,
                                 1e5,
                                 "no local rate dependence at the band's I (b I < 1 % of mu_s)",
                                 "no local rheology (g_loc -> 0)"},
                                {"A",
                                 1e-3,
                                 10,
                                 "the local limit mu = mu_s + b I (no cooperativity)",
                                 "a cooperativity length of the cell's size"}};
                for (const double b :
                     {std::max(1.0, 3 * b_low), std::max(10.0, 30 * b_low)})
                  for (const double A : {0.1, 0.5})
                    starts.push_back({b, A});
              }
            c.fixed["mu_s"] = {
              {"from",
               "the yield value: the local limit mu = mu_s + b I fitted to the flowing bins' "
               "stresses (calibration candidates, nonlocal_fluidity.local_limit)"},
              {"value", in.mu_s},
              {"stderr", number(in.mu_s_stderr)}};
          }
        const json fixed = c.fixed;
        c = fit_flow_or_limit(problem, start, free, starts, data, options, log);
        c.fixed = fixed;
        if (!c.limit.is_null())
          c.fixed[c.limit["parameter"].get<std::string>()] = {
            {"from",
             "the bound the flow fit runs to: " +
               c.limit["law"].get<std::string>()},
            {"value", c.limit["value"]}};
        if (c.ok())
          {
            const double t = c.fit.t_quantile;
            for (std::size_t j = 0; j < c.free.size(); ++j)
              c.uncertainty[c.free[j]] =
                log_interval(c.fit.theta[j], c.fit.stderr_[j], t);
            if (family == "stretched_exponential")
              {
                for (const auto &[k, v] : in.yield_uncertainty.items())
                  c.uncertainty[k] = v;
              }
            else if (family == "power_law")
              {
                const auto &pl = std::get<law::PowerLaw>(c.law);
                const auto [mu_ref, se] =
                  power_law_level(sel, pl.gamma_dot_ref, pl.n, rest);
                law::PowerLaw with_level = pl;
                with_level.mu_ref        = mu_ref;
                c.law                    = with_level;
                c.uncertainty["mu_ref"]  = interval(mu_ref, se, t_mu);
                c.fixed["mu_ref"]        = {
                         {"from",
                          "weighted least squares of mu = mu_ref (gamma_dot / gamma_dot_ref)^n on the "
                                 "moving bins' stresses, at the flow's n"},
                         {"value", mu_ref}};
                c.fixed["gamma_dot_ref"] = {
                  {"from", "the geometric mean strain rate of the moving bins"},
                  {"value", pl.gamma_dot_ref}};
              }
            else
              {
                // The flow fixes mu_2 / mu_s (mu_of_I), b / mu_s and A^2 / mu_s
                // (nonlocal): mu_s's interval carries into theirs exactly
                // (added in quadrature to the flow's).
                const double rel      = in.mu_s_stderr / in.mu_s;
                c.uncertainty["mu_s"] = interval(in.mu_s, in.mu_s_stderr, t_mu);
                for (std::size_t j = 0; j < c.free.size(); ++j)
                  {
                    const double power   = c.free[j] == "A"   ? 0.5 :
                                           c.free[j] == "I_0" ? 0.0 :
                                                                1.0;
                    const double carried = power * rel * c.fit.theta[j];
                    if (power > 0 && std::isfinite(carried))
                      c.uncertainty[c.free[j]] =
                        log_interval(c.fit.theta[j],
                                     std::hypot(c.fit.stderr_[j], carried),
                                     t);
                  }
                c.fixed["mu_s"]["carried_into"] =
                  family == "mu_of_I" ?
                    "mu_2 (the flow fixes mu_2 / mu_s)" :
                    "b and A (the flow fixes b / mu_s and A^2 / mu_s)";
              }
          }
        candidates.push_back(c);
      }

    // The law written: the lowest flow AIC (every family on the same bins and
    // weights), or MODEL.
    const FlowCandidate *chosen = nullptr;
    for (const auto &c : candidates)
      if (c.ok() && (!chosen || c.fit.aic < chosen->fit.aic))
        chosen = &c;
    if (!model.empty())
      chosen = candidates.front().ok() ? &candidates.front() : nullptr;
    auto candidate_json = [&](const FlowCandidate &c) {
      json j = {{"model", c.model},
                {"status", c.status},
                {"fixed", c.fixed},
                {"fe_solves", c.fe_solves},
                {"seconds", c.seconds},
                {"free", c.free}};
      if (!c.limit.is_null())
        j["limit"] = c.limit;
      if (!c.ok())
        return j;
      j["parameters"]  = law::parameters_to_json(c.law);
      j["uncertainty"] = c.uncertainty;
      j["fit"]         = {{"rmse", c.rms},
                          {"chi2", c.chi2},
                          {"aic", c.fit.aic},
                          {"n_points", c.fit.n},
                          {"s2", c.fit.s2},
                          {"iterations", c.fit.iterations},
                          {"fe_solves", c.fe_solves}};
      return j;
    };
    json flow_candidates = json::array();
    for (const auto &c : candidates)
      flow_candidates.push_back(candidate_json(c));
    if (!chosen)
      {
        const FlowCandidate &c     = candidates.front();
        const auto           colon = c.status.find(':');
        const std::string    parameter =
          colon == std::string::npos ? first : c.status.substr(0, colon);
        throw InputError(file,
                         "parameters/" +
                           (parameter.find(' ') == std::string::npos ?
                              parameter :
                              first),
                         (model.empty() ? std::string("no law family could") :
                                          model + " cannot") +
                           " be fitted to the flow: " + c.status);
      }

    json doc        = stress;
    json parameters = law::parameters_to_json(chosen->law);
    parameters["d"] = fields.d_mean;
    if (fields.rho_p > 0)
      parameters["rho_p"] = fields.rho_p;
    json uncertainty = chosen->uncertainty;
    if (chosen->model == "stretched_exponential")
      {
        const json &evo = stress["claims"]["5_evolution"];
        if (evo.contains("parameters") && evo["parameters"].contains("beta"))
          {
            parameters["beta"]  = evo["parameters"]["beta"];
            uncertainty["beta"] = evo["uncertainty"]["beta"];
          }
        else
          {
            uncertainty["beta"] = {
              {"status",
               "not calibrated (beta = 0): " +
                 evo.value("status", std::string("no windows"))}};
          }
      }
    doc["model"]       = chosen->model;
    doc["references"]  = law::model_references(chosen->model);
    doc["parameters"]  = parameters;
    doc["uncertainty"] = uncertainty;
    doc["fit"]         = {
              {"method",
               "flow: PDE-constrained least squares, the deal.II solver in the loop (Levenberg-Marquardt on log "
                       "theta, Jacobian from the converged Newton system)"},
              {"objective",
               "sum over the selected bins of ((omega_FE - omega_DEM) / (Omega sigma))^2, sigma the block "
                       "standard error of omega/Omega raised to " +
                 std::to_string(options.stderr_floor)},
              {"rmse", chosen->rms},
              {"aic", chosen->fit.aic},
              {"n_points", chosen->fit.n},
              {"fe_solves", chosen->fe_solves},
              {"iterations", chosen->fit.iterations},
              {"seconds", chosen->seconds},
              {"flow_residual",
               {{"chi2", chosen->chi2},
                {"rms_omega_over_Omega", chosen->rms},
                {"s2", chosen->fit.s2}}},
              {"free_parameters", chosen->free},
              {"fixed", chosen->fixed},
              {"selected_by", model.empty() ? "lowest flow aic" : "--model"},
              {"mesh",
               {{"degree", problem.degree}, {"refinements", problem.refinements}}},
              {"bins",
               {{"used", data.size()},
                {"stderr_floored", data.floored},
                {"stderr_floor", data.stderr_floor}}},
              {"stress_fit", {{"model", stress["model"]}, {"fit", stress["fit"]}}}};
    if (!chosen->limit.is_null())
      doc["fit"]["limit"] = chosen->limit;
    doc["flow_candidates"]  = flow_candidates;
    doc["source"]["method"] = "flow";
    log << "shearband calibrate --flow: model " << chosen->model << " ("
        << doc["fit"]["selected_by"].get<std::string>() << ")\n";
    return doc;
  }

} // namespace shearband::flowfit
