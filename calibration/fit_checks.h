// Checks of a fitted law that turn a fit into a refusal: a law law.json would
// not accept, a scale the fit ran to far outside the data, an envelope that is
// not a yield surface. Internal to calibration/.
#pragma once

#include <string>
#include <vector>

#include "calibration/fit_models.h"
#include "calibration/laws.h"
#include "calibration/least_squares.h"

namespace shearband::calibration
{

  // The yield-surface forms every fit over forms tries, in this order.
  inline const std::vector<YieldForm> yield_forms = {YieldForm::constant,
                                                     YieldForm::linear,
                                                     YieldForm::exponential};

  // "" for a law the law.json reader accepts, else its message.
  std::string
  law_check(const law::Law &l);

  // Throws NotIdentifiable when parameter NAME of R lies more than a factor 10
  // outside the positive values of X, or alpha ran below 0.02.
  void
  check_scale(const FitResult           &r,
              const std::string         &name,
              const std::vector<double> &x);

  // Throws NotIdentifiable when SPEC at R's parameters is not a valid yield
  // surface.
  void
  check_yield_surface(const ModelSpec &spec, const FitResult &r);

} // namespace shearband::calibration
