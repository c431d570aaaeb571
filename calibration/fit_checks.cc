#include "calibration/fit_checks.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/errors.h"

namespace shearband::calibration
{

  // A law the law.json reader accepts (mu_max > 0, mu_2 >= mu_s, mu_max(0) >
  // 0, ...).
  std::string
  law_check(const law::Law &l)
  {
    try
      {
        law::law_from_json(law::law_to_json(l), "fit");
      }
    catch (const InputError &e)
      {
        return e.what();
      }
    return "";
  }

  // A rate (or I) scale the fit ran to, far outside the data, is not resolved
  // by them: the stretched exponential (or mu(I)) is then flat over the
  // measured range.
  void
  check_scale(const FitResult           &r,
              const std::string         &name,
              const std::vector<double> &x)
  {
    double lo = INFINITY, hi = 0;
    for (double v : x)
      if (v > 0)
        lo = std::min(lo, v), hi = std::max(hi, v);
    for (std::size_t j = 0; j < r.names.size(); ++j)
      {
        if (r.names[j] == "alpha" && r.theta[j] < 0.02)
          {
            std::ostringstream m;
            m << "the fit ran to alpha = " << r.theta[j]
              << ": the data show no rise with the rate";
            throw NotIdentifiable("alpha", m.str());
          }
        if (r.names[j] != name)
          continue;
        if (!(r.theta[j] >= lo / 10 && r.theta[j] <= 10 * hi))
          {
            std::ostringstream m;
            m << "the fit ran to " << name << " = " << r.theta[j]
              << ", more than a factor 10 outside the measured range [" << lo
              << ", " << hi << "]: the data do not resolve "
              << (name == "p_0" ? "the curvature of the yield surface" :
                                  "the rise of the stress ratio");
            throw NotIdentifiable(name, m.str());
          }
      }
  }

  // Envelopes are yield surfaces: mu_max(p) > 0 at p = 0 (the laws' own
  // check).
  void
  check_yield_surface(const ModelSpec &spec, const FitResult &r)
  {
    const std::string bad = law_check(spec.to_law(r.theta));
    if (!bad.empty())
      throw NotIdentifiable(r.names[0], "not a valid yield surface: " + bad);
  }

} // namespace shearband::calibration
