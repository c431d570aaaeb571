// How the calibration writes a fit into law.json: numbers (NaN and inf as
// null, so the file stays JSON), parameters by name, standard errors and 95 %
// intervals, a fit's figures of merit. Internal to calibration/.
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "calibration/least_squares.h"

namespace shearband::calibration
{

  nlohmann::json
  number(double x);
  nlohmann::json
  parameters_json(const FitResult &r);
  nlohmann::json
  uncertainty_json(const FitResult &r);
  nlohmann::json
  correlation_json(const FitResult &r);
  nlohmann::json
  fit_json(const FitResult &r, const std::string &weights);
  nlohmann::json
  interval_json(double value, double lo, double hi);

} // namespace shearband::calibration
