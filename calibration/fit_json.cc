#include "calibration/fit_json.h"

#include <cmath>

namespace shearband::calibration
{

  using nlohmann::json;

  json
  number(double x)
  {
    return std::isfinite(x) ? json(x) : json(nullptr);
  }

  json
  parameters_json(const FitResult &r)
  {
    json p = json::object();
    for (std::size_t j = 0; j < r.names.size(); ++j)
      p[r.names[j]] = number(r.theta[j]);
    return p;
  }

  json
  uncertainty_json(const FitResult &r)
  {
    json u = json::object();
    for (std::size_t j = 0; j < r.names.size(); ++j)
      u[r.names[j]] = {{"stderr", number(r.stderr_[j])},
                       {"ci95", {number(r.lower[j]), number(r.upper[j])}}};
    return u;
  }

  json
  correlation_json(const FitResult &r)
  {
    json c = json::array();
    for (Eigen::Index i = 0; i < r.covariance.rows(); ++i)
      {
        json row = json::array();
        for (Eigen::Index j = 0; j < r.covariance.cols(); ++j)
          row.push_back(
            number(r.covariance(i, j) /
                   std::sqrt(r.covariance(i, i) * r.covariance(j, j))));
        c.push_back(row);
      }
    return c;
  }

  json
  fit_json(const FitResult &r, const std::string &weights)
  {
    return {{"rmse", number(r.rmse)},
            {"aic", number(r.aic)},
            {"cv_rmse", number(r.cv_rmse)},
            {"n_points", r.n},
            {"iterations", r.iterations},
            {"residual_scale", number(std::sqrt(r.s2))},
            {"weights", weights},
            {"interval_method", r.interval_method},
            {"correlation", correlation_json(r)}};
  }

  json
  interval_json(double value, double lo, double hi)
  {
    return {{"value", number(value)}, {"ci95", {number(lo), number(hi)}}};
  }

} // namespace shearband::calibration
