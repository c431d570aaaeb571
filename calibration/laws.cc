#include "calibration/laws.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "common/errors.h"

namespace shearband::law
{

  namespace
  {

    constexpr double infinity = std::numeric_limits<double>::infinity();

    void
    check_arguments(double gamma_dot, double p)
    {
      if (!(gamma_dot >= 0.0) || !(p >= 0.0))
        {
          std::ostringstream s;
          s << "law evaluation needs gamma_dot >= 0 and p >= 0 (got gamma_dot = "
            << gamma_dot << " 1/s, p = " << p << " Pa)";
          throw std::domain_error(s.str());
        }
    }

    // The inertial number I = gamma_dot d / sqrt(p / rho_p) and dI/dgamma_dot.
    // At p = 0 the confinement vanishes: I = 0 without flow and +infinity with
    // flow.
    struct Inertial
    {
      double I, dI_dgamma_dot;
    };
    Inertial
    inertial_number(double gamma_dot, double p, double d, double rho_p)
    {
      if (p == 0.0)
        return {gamma_dot == 0.0 ? 0.0 : infinity, infinity};
      const double factor = d / std::sqrt(p / rho_p);
      return {gamma_dot * factor, factor};
    }

    struct MuValueVisitor
    {
      double gamma_dot, p;

      MuValue
      operator()(const PowerLaw &l) const
      {
        const double x = gamma_dot / l.gamma_dot_ref;
        return {l.mu_ref * std::pow(x, l.n),
                l.mu_ref * l.n * std::pow(x, l.n - 1.0) / l.gamma_dot_ref,
                0.0};
      }
      MuValue
      operator()(const StretchedExponential &l) const
      {
        const double x  = gamma_dot / l.gamma_dot_0;
        const double xa = std::pow(x, l.alpha);
        const double e  = std::exp(-xa);
        const double m  = l.mu_max.value(p);
        // d/dx [1 - exp(-x^a)] = a x^(a-1) exp(-x^a)
        return {m * (1.0 - e),
                m * e * l.alpha * std::pow(x, l.alpha - 1.0) / l.gamma_dot_0,
                l.mu_max.derivative(p) * (1.0 - e)};
      }
      MuValue
      operator()(const MuOfI &l) const
      {
        const auto [I, dI] = inertial_number(gamma_dot, p, l.d, l.rho_p);
        const double dmu   = l.mu_2 - l.mu_s;
        if (std::isinf(I))
          return {l.mu_2, 0.0, -infinity}; // p = 0 with flow: the mu_2 limit
        // mu = mu_s + dmu I / (I + I_0);  dmu/dI = dmu I_0 / (I + I_0)^2; dI/dp
        // = -I / (2 p)
        const double dmu_dI = dmu * l.I_0 / ((I + l.I_0) * (I + l.I_0));
        return {l.mu_s + dmu * I / (I + l.I_0),
                dmu_dI * dI,
                p > 0.0 ? -dmu_dI * I / (2.0 * p) : 0.0};
      }
      MuValue
      operator()(const RateIndependent &l) const
      {
        return {l.mu_max.value(p), 0.0, l.mu_max.derivative(p)};
      }
      MuValue
      operator()(const NonlocalFluidity &l) const
      {
        return l.local(gamma_dot, p);
      }
    };

  } // namespace

  // ---------------------------------------------------------------- yield
  // surface

  double
  YieldSurface::value(double p) const
  {
    switch (form)
      {
        case Form::constant:
          return mu_max;
        case Form::linear:
          return mu_max + slope * p;
        case Form::exponential:
          return mu_max + delta * std::exp(-p / p_0);
      }
    return mu_max;
  }

  double
  YieldSurface::derivative(double p) const
  {
    switch (form)
      {
        case Form::constant:
          return 0.0;
        case Form::linear:
          return slope;
        case Form::exponential:
          return -delta / p_0 * std::exp(-p / p_0);
      }
    return 0.0;
  }

  // ---------------------------------------------------------------- nonlocal
  // fluidity

  NonlocalFluidity::Value
  NonlocalFluidity::g_loc(double mu, double p) const
  {
    if (!(mu > mu_s))
      return {0.0, 0.0, 0.0};
    const double c     = std::sqrt(p / rho_p) / (b * d);
    const double value = c * (1.0 - mu_s / mu);
    return {value,
            c * mu_s / (mu * mu),
            p > 0.0 ? value / (2.0 * p) : infinity};
  }

  NonlocalFluidity::Value
  NonlocalFluidity::xi(double mu) const
  {
    const double distance = std::abs(mu - mu_s);
    if (distance == 0.0)
      return {infinity, 0.0, 0.0};
    const double value = A * d / std::sqrt(distance);
    const double sign  = mu > mu_s ? 1.0 : -1.0;
    return {value, -0.5 * value / distance * sign, 0.0};
  }

  MuValue
  NonlocalFluidity::local(double gamma_dot, double p) const
  {
    check_arguments(gamma_dot, p);
    const auto [I, dI] = inertial_number(gamma_dot, p, d, rho_p);
    if (std::isinf(I))
      throw std::domain_error(
        "nonlocal_fluidity local limit mu_s + b I is unbounded at p = 0 with gamma_dot > 0");
    return {mu_s + b * I, b * dI, p > 0.0 ? -b * I / (2.0 * p) : 0.0};
  }

  // ---------------------------------------------------------------- evaluation

  MuValue
  evaluate(const Law &law, double gamma_dot, double p)
  {
    check_arguments(gamma_dot, p);
    return std::visit(MuValueVisitor{gamma_dot, p}, law);
  }

  std::string
  model_name(const Law &law)
  {
    struct Name
    {
      std::string
      operator()(const PowerLaw &) const
      {
        return "power_law";
      }
      std::string
      operator()(const StretchedExponential &) const
      {
        return "stretched_exponential";
      }
      std::string
      operator()(const MuOfI &) const
      {
        return "mu_of_I";
      }
      std::string
      operator()(const RateIndependent &) const
      {
        return "rate_independent";
      }
      std::string
      operator()(const NonlocalFluidity &) const
      {
        return "nonlocal_fluidity";
      }
    };
    return std::visit(Name{}, law);
  }

  // ---------------------------------------------------------------- parameters

  namespace
  {

    const char *const parameter_table[] = {"mu_ref",
                                           "gamma_dot_ref",
                                           "n",
                                           "mu_max",
                                           "mu_max_slope",
                                           "mu_max_delta",
                                           "p_0",
                                           "gamma_dot_0",
                                           "alpha",
                                           "mu_s",
                                           "mu_2",
                                           "I_0",
                                           "b",
                                           "A"};

    std::string
    name_of(Parameter k)
    {
      return parameter_table[static_cast<int>(k)];
    }

    // The member that holds parameter K in LAW, or nullptr when the family has
    // no such parameter.
    double *
    slot(Law &law, Parameter k)
    {
      using P    = Parameter;
      auto yield = [k](YieldSurface &y) -> double * {
        switch (k)
          {
            case P::mu_max:
              return &y.mu_max;
            case P::mu_max_slope:
              return y.form == YieldSurface::Form::linear ? &y.slope : nullptr;
            case P::mu_max_delta:
              return y.form == YieldSurface::Form::exponential ? &y.delta :
                                                                 nullptr;
            case P::p_0:
              return y.form == YieldSurface::Form::exponential ? &y.p_0 :
                                                                 nullptr;
            default:
              return nullptr;
          }
      };
      if (auto *l = std::get_if<PowerLaw>(&law))
        return k == P::mu_ref        ? &l->mu_ref :
               k == P::gamma_dot_ref ? &l->gamma_dot_ref :
               k == P::n             ? &l->n :
                                       nullptr;
      if (auto *l = std::get_if<StretchedExponential>(&law))
        return k == P::gamma_dot_0 ? &l->gamma_dot_0 :
               k == P::alpha       ? &l->alpha :
                                     yield(l->mu_max);
      if (auto *l = std::get_if<MuOfI>(&law))
        return k == P::mu_s ? &l->mu_s :
               k == P::mu_2 ? &l->mu_2 :
               k == P::I_0  ? &l->I_0 :
                              nullptr;
      if (auto *l = std::get_if<RateIndependent>(&law))
        return yield(l->mu_max);
      if (auto *l = std::get_if<NonlocalFluidity>(&law))
        return k == P::mu_s ? &l->mu_s :
               k == P::b    ? &l->b :
               k == P::A    ? &l->A :
                              nullptr;
      return nullptr;
    }

    // d mu_max / d theta_k of a yield surface (0 for a parameter it does not
    // have).
    double
    yield_derivative(const YieldSurface &y, Parameter k, double p)
    {
      switch (k)
        {
          case Parameter::mu_max:
            return 1.0;
          case Parameter::mu_max_slope:
            return y.form == YieldSurface::Form::linear ? p : 0.0;
          case Parameter::mu_max_delta:
            return y.form == YieldSurface::Form::exponential ?
                     std::exp(-p / y.p_0) :
                     0.0;
          case Parameter::p_0:
            return y.form == YieldSurface::Form::exponential ?
                     y.delta * std::exp(-p / y.p_0) * p / (y.p_0 * y.p_0) :
                     0.0;
          default:
            return 0.0;
        }
    }

  } // namespace

  std::vector<std::string>
  parameter_names(const Law &law)
  {
    std::vector<std::string> names;
    Law                      copy = law;
    for (int k = 0; k <= static_cast<int>(Parameter::A); ++k)
      if (slot(copy, static_cast<Parameter>(k)))
        names.push_back(parameter_table[k]);
    return names;
  }

  Parameter
  parameter_of(const Law &law, const std::string &name)
  {
    Law copy = law;
    for (int k = 0; k <= static_cast<int>(Parameter::A); ++k)
      if (name == parameter_table[k] && slot(copy, static_cast<Parameter>(k)))
        return static_cast<Parameter>(k);
    throw std::invalid_argument("parameters/" + name + ": " + model_name(law) +
                                " has no such parameter");
  }

  double
  parameter_value(const Law &law, Parameter k)
  {
    Law           copy = law;
    const double *v    = slot(copy, k);
    if (!v)
      throw std::invalid_argument("parameters/" + name_of(k) + ": " +
                                  model_name(law) + " has no such parameter");
    return *v;
  }

  void
  set_parameter(Law &law, Parameter k, double value)
  {
    double *v = slot(law, k);
    if (!v)
      throw std::invalid_argument("parameters/" + name_of(k) + ": " +
                                  model_name(law) + " has no such parameter");
    *v = value;
  }

  double
  mu_parameter_derivative(const Law &law,
                          Parameter  k,
                          double     gamma_dot,
                          double     p)
  {
    check_arguments(gamma_dot, p);
    using P = Parameter;
    if (const auto *l = std::get_if<PowerLaw>(&law))
      {
        const double x  = gamma_dot / l->gamma_dot_ref,
                     mu = l->mu_ref * std::pow(x, l->n);
        if (k == P::mu_ref)
          return mu / l->mu_ref;
        if (k == P::gamma_dot_ref)
          return -l->n * mu / l->gamma_dot_ref;
        if (k == P::n)
          return x > 0 ? mu * std::log(x) : 0.0;
        return 0.0;
      }
    if (const auto *l = std::get_if<StretchedExponential>(&law))
      {
        const double x = gamma_dot / l->gamma_dot_0, xa = std::pow(x, l->alpha),
                     e = std::exp(-xa);
        const double m = l->mu_max.value(p);
        // d/dtheta [1 - exp(-x^a)] = exp(-x^a) d(x^a)/dtheta
        if (k == P::gamma_dot_0)
          return m * e * xa * (-l->alpha / l->gamma_dot_0);
        if (k == P::alpha)
          return x > 0 ? m * e * xa * std::log(x) : 0.0;
        return yield_derivative(l->mu_max, k, p) * (1.0 - e);
      }
    if (const auto *l = std::get_if<MuOfI>(&law))
      {
        const auto [I, dI] = inertial_number(gamma_dot, p, l->d, l->rho_p);
        (void)dI;
        const double f =
          std::isinf(I) ? 1.0 : I / (I + l->I_0); // mu = mu_s + (mu_2 - mu_s) f
        if (k == P::mu_s)
          return 1.0 - f;
        if (k == P::mu_2)
          return f;
        if (k == P::I_0)
          return std::isinf(I) ?
                   0.0 :
                   -(l->mu_2 - l->mu_s) * I / ((I + l->I_0) * (I + l->I_0));
        return 0.0;
      }
    if (const auto *l = std::get_if<RateIndependent>(&law))
      return yield_derivative(l->mu_max, k, p);
    if (const auto *l = std::get_if<NonlocalFluidity>(&law))
      {
        if (k == P::mu_s)
          return 1.0;
        if (k == P::b)
          return inertial_number(gamma_dot, p, l->d, l->rho_p).I;
        return 0.0;
      }
    return 0.0;
  }

  // ---------------------------------------------------------------- law.json

  namespace
  {

    using nlohmann::json;

    // Reads the "parameters" object of one model and checks each entry as it is
    // taken.
    class ParameterReader
    {
    public:
      ParameterReader(const json              &parameters,
                      const std::string       &file,
                      std::vector<std::string> allowed)
        : parameters_(parameters)
        , file_(file)
        , allowed_(std::move(allowed))
      {
        if (!parameters_.is_object())
          throw InputError(file_, "parameters", "must be a JSON object");
        for (const auto &item : parameters_.items())
          {
            bool known = false;
            for (const auto &a : allowed_)
              known = known || a == item.key();
            if (!known)
              throw InputError(file_,
                               "parameters/" + item.key(),
                               "unknown parameter; allowed: " + list());
          }
      }

      bool
      has(const std::string &name) const
      {
        return parameters_.contains(name);
      }

      // A required finite number; `ok` states the allowed range, e.g. "> 0".
      double
      number(const std::string &name,
             const std::string &range,
             bool (*ok)(double)) const
      {
        if (!has(name))
          throw InputError(file_,
                           "parameters/" + name,
                           "missing (a number " + range + ")");
        const json &v = parameters_.at(name);
        if (!v.is_number())
          throw InputError(file_,
                           "parameters/" + name,
                           "must be a number " + range);
        const double x = v.get<double>();
        if (!std::isfinite(x) || !ok(x))
          {
            std::ostringstream s;
            s << x << " is out of range; allowed: " << range;
            throw InputError(file_, "parameters/" + name, s.str());
          }
        return x;
      }

      std::string
      text(const std::string &name, const std::string &fallback) const
      {
        if (!has(name))
          return fallback;
        const json &v = parameters_.at(name);
        if (!v.is_string())
          throw InputError(file_, "parameters/" + name, "must be a string");
        return v.get<std::string>();
      }

      const std::string &
      file() const
      {
        return file_;
      }

    private:
      std::string
      list() const
      {
        std::string s;
        for (const auto &a : allowed_)
          s += (s.empty() ? "" : ", ") + a;
        return s;
      }
      const json              &parameters_;
      const std::string       &file_;
      std::vector<std::string> allowed_;
    };

    bool
    positive(double x)
    {
      return x > 0.0;
    }
    bool
    non_negative(double x)
    {
      return x >= 0.0;
    }
    bool
    any(double)
    {
      return true;
    }

    const std::vector<std::string> yield_names = {"mu_max",
                                                  "mu_max_form",
                                                  "mu_max_slope",
                                                  "mu_max_delta",
                                                  "p_0"};

    std::vector<std::string>
    with(std::vector<std::string> names, const std::vector<std::string> &more)
    {
      names.insert(names.end(), more.begin(), more.end());
      return names;
    }

    YieldSurface
    read_yield_surface(const ParameterReader &in)
    {
      YieldSurface y;
      y.mu_max               = in.number("mu_max", "> 0", positive);
      const std::string form = in.text("mu_max_form", "constant");
      if (form == "constant")
        {
          y.form = YieldSurface::Form::constant;
        }
      else if (form == "linear")
        {
          y.form  = YieldSurface::Form::linear;
          y.slope = in.number("mu_max_slope", "(1/Pa, any finite value)", any);
        }
      else if (form == "exponential")
        {
          y.form = YieldSurface::Form::exponential;
          y.p_0  = in.number("p_0", "> 0 (Pa)", positive);
          y.delta =
            in.number("mu_max_delta",
                      "> -mu_max (mu_max(0) = mu_max + mu_max_delta > 0)",
                      any);
          if (!(y.mu_max + y.delta > 0.0))
            throw InputError(
              in.file(),
              "parameters/mu_max_delta",
              "mu_max + mu_max_delta must be > 0 (mu_max at p = 0)");
        }
      else
        {
          throw InputError(
            in.file(),
            "parameters/mu_max_form",
            "'" + form +
              "' is not allowed; allowed: constant, linear, exponential");
        }
      return y;
    }

    void
    write_yield_surface(const YieldSurface &y, json &out)
    {
      out["mu_max"] = y.mu_max;
      switch (y.form)
        {
          case YieldSurface::Form::constant:
            out["mu_max_form"] = "constant";
            break;
          case YieldSurface::Form::linear:
            out["mu_max_form"]  = "linear";
            out["mu_max_slope"] = y.slope;
            break;
          case YieldSurface::Form::exponential:
            out["mu_max_form"]  = "exponential";
            out["mu_max_delta"] = y.delta;
            out["p_0"]          = y.p_0;
            break;
        }
    }

    // d and rho_p may accompany every model (law.json records the particles it
    // came from).
    const std::vector<std::string> particle_names = {"d", "rho_p"};

  } // namespace

  Law
  law_from_json(const json &document, const std::string &file)
  {
    if (!document.is_object())
      throw InputError(file, "", "law.json must be a JSON object");
    if (!document.contains("model") || !document.at("model").is_string())
      throw InputError(
        file,
        "model",
        "missing or not a string; allowed: power_law, stretched_exponential, mu_of_I, "
        "rate_independent, nonlocal_fluidity");
    if (!document.contains("parameters"))
      throw InputError(file, "parameters", "missing (a JSON object)");
    const std::string model = document.at("model").get<std::string>();
    const json       &p     = document.at("parameters");

    if (model == "power_law")
      {
        const ParameterReader in(
          p, file, with({"mu_ref", "gamma_dot_ref", "n"}, particle_names));
        return PowerLaw{in.number("mu_ref", "> 0", positive),
                        in.number("gamma_dot_ref", "> 0 (1/s)", positive),
                        in.number("n", "> 0", positive)};
      }
    if (model == "stretched_exponential")
      {
        const ParameterReader in(p,
                                 file,
                                 with(with({"gamma_dot_0", "alpha", "beta"},
                                           yield_names),
                                      particle_names));
        StretchedExponential  l;
        l.mu_max      = read_yield_surface(in);
        l.gamma_dot_0 = in.number("gamma_dot_0", "> 0 (1/s)", positive);
        l.alpha       = in.number("alpha", "> 0", positive);
        l.beta        = in.number("beta", ">= 0", non_negative);
        return l;
      }
    if (model == "mu_of_I")
      {
        const ParameterReader in(p,
                                 file,
                                 {"mu_s", "mu_2", "I_0", "d", "rho_p"});
        MuOfI                 l;
        l.mu_s = in.number("mu_s", ">= 0", non_negative);
        l.mu_2 = in.number("mu_2", ">= mu_s", any);
        if (!(l.mu_2 >= l.mu_s))
          throw InputError(file, "parameters/mu_2", "must be >= mu_s");
        l.I_0   = in.number("I_0", "> 0", positive);
        l.d     = in.number("d", "> 0 (m)", positive);
        l.rho_p = in.number("rho_p", "> 0 (kg/m^3)", positive);
        return l;
      }
    if (model == "rate_independent")
      {
        const ParameterReader in(p, file, with(yield_names, particle_names));
        return RateIndependent{read_yield_surface(in)};
      }
    if (model == "nonlocal_fluidity")
      {
        const ParameterReader in(p, file, {"mu_s", "b", "A", "d", "rho_p"});
        NonlocalFluidity      l;
        l.mu_s  = in.number("mu_s", "> 0", positive);
        l.b     = in.number("b", "> 0", positive);
        l.A     = in.number("A", ">= 0", non_negative);
        l.d     = in.number("d", "> 0 (m)", positive);
        l.rho_p = in.number("rho_p", "> 0 (kg/m^3)", positive);
        return l;
      }
    throw InputError(
      file,
      "model",
      "'" + model +
        "' is not allowed; allowed: power_law, stretched_exponential, mu_of_I, "
        "rate_independent, nonlocal_fluidity");
  }

  Law
  read_law_file(const std::string &path)
  {
    std::ifstream in(path);
    if (!in)
      throw InputError(path, "", "cannot open the law file");
    json document;
    try
      {
        in >> document;
      }
    catch (const json::exception &e)
      {
        throw InputError(path, "", std::string("not valid JSON: ") + e.what());
      }
    return law_from_json(document, path);
  }

  json
  parameters_to_json(const Law &law)
  {
    struct Writer
    {
      json
      operator()(const PowerLaw &l) const
      {
        return {{"mu_ref", l.mu_ref},
                {"gamma_dot_ref", l.gamma_dot_ref},
                {"n", l.n}};
      }
      json
      operator()(const StretchedExponential &l) const
      {
        json out = {{"gamma_dot_0", l.gamma_dot_0},
                    {"alpha", l.alpha},
                    {"beta", l.beta}};
        write_yield_surface(l.mu_max, out);
        return out;
      }
      json
      operator()(const MuOfI &l) const
      {
        return {{"mu_s", l.mu_s},
                {"mu_2", l.mu_2},
                {"I_0", l.I_0},
                {"d", l.d},
                {"rho_p", l.rho_p}};
      }
      json
      operator()(const RateIndependent &l) const
      {
        json out = json::object();
        write_yield_surface(l.mu_max, out);
        return out;
      }
      json
      operator()(const NonlocalFluidity &l) const
      {
        return {{"mu_s", l.mu_s},
                {"b", l.b},
                {"A", l.A},
                {"d", l.d},
                {"rho_p", l.rho_p}};
      }
    };
    return std::visit(Writer{}, law);
  }

  json
  law_to_json(const Law &law)
  {
    return {{"model", model_name(law)},
            {"parameters", parameters_to_json(law)}};
  }

  std::vector<std::string>
  model_references(const std::string &model)
  {
    const std::string seed =
      "S. Luding, Constitutive relations for the shear band evolution in granular matter under large strain, "
      "Particuology 6, 501-505 (2008)";
    if (model == "stretched_exponential" || model == "rate_independent")
      {
        std::vector<std::string> r = {seed};
        if (model == "rate_independent")
          r.push_back(
            "T. Unger, J. Torok, J. Kertesz, D. E. Wolf, Shear band formation in granular media as a "
            "variational problem, Phys. Rev. Lett. 92, 214301 (2004)");
        return r;
      }
    if (model == "mu_of_I")
      return {
        "P. Jop, Y. Forterre, O. Pouliquen, A constitutive law for dense granular flows, Nature 441, 727-730 "
        "(2006)"};
    if (model == "nonlocal_fluidity")
      return {
        "D. L. Henann, K. Kamrin, A predictive, size-dependent continuum model for dense granular flows, "
        "PNAS 110, 6730-6735 (2013)",
        "K. Kamrin, G. Koval, Nonlocal constitutive relation for steady granular flow, Phys. Rev. Lett. 108, "
        "178301 (2012)"};
    return {};
  }

  const std::vector<Family> &
  families()
  {
    static const std::vector<Family> all = {{"stretched_exponential",
                                             true,
                                             true},
                                            {"mu_of_I", true, true},
                                            {"power_law", true, true},
                                            {"rate_independent", true, false},
                                            {"nonlocal_fluidity", false, true}};
    return all;
  }

  namespace
  {

    std::vector<std::string>
    names_where(bool Family::*flag)
    {
      std::vector<std::string> names;
      for (const auto &f : families())
        if (!flag || f.*flag)
          names.push_back(f.name);
      return names;
    }

  } // namespace

  std::vector<std::string>
  family_names()
  {
    return names_where(nullptr);
  }
  std::vector<std::string>
  stress_family_names()
  {
    return names_where(&Family::from_stresses);
  }
  std::vector<std::string>
  flow_family_names()
  {
    return names_where(&Family::from_flow);
  }

  void
  check_family(const std::string &name,
               const std::string &file,
               const std::string &entry)
  {
    std::string allowed;
    for (const auto &f : families())
      {
        if (name == f.name)
          return;
        allowed += (allowed.empty() ? "" : ", ") + std::string(f.name);
      }
    throw InputError(file,
                     entry,
                     "'" + name + "' is not a model; allowed: " + allowed);
  }

} // namespace shearband::law
