// The seed's six claims (DESIGN.md §4) measured on the selected bins and the
// transient: the yield surface, the anisotropy against mu_macro, the lower
// envelope, the shear path, the evolution law, sigma_rz. Each is a law.json
// "claims" entry with its method, numbers and intervals, or the reason it has
// none. Internal to calibration/ (calibrate.cc is the orchestrator).
#pragma once

#include <nlohmann/json.hpp>

#include <ostream>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/candidates.h"
#include "calibration/selection.h"

namespace shearband::calibration
{

  struct SeedClaims
  {
    nlohmann::json claims = nlohmann::json::object();
    double         beta   = 0; // the evolution rate, 0 when not fitted
    bool           evolution_fitted = false;
  };

  // 2, on its own for the tests: the bins' anisotropy (ours, and with sigma_D
  // the Mohr-circle radius) against mu_macro(p), the upper envelope of mu.
  nlohmann::json
  anisotropy_below_mu_macro_claim(const CalibrationBins    &bins,
                                  const CalibrationOptions &o);

  // 6, on its own for the tests: sigma_rz against its standard errors; BLOCKS
  // is the fields file's number of blocks (the standard errors' degrees of
  // freedom + 1).
  nlohmann::json
  sigma_rz_claim(const Selection &sel, double blocks);

  // Each claim's "verdict" row from its entry (the six entries must exist as
  // objects); on its own for the tests.
  void
  add_claim_verdicts(nlohmann::json &claims);

  SeedClaims
  seed_claims(const FieldsData             &fields,
              const Selection              &sel,
              const CalibrationBins        &bins,
              const std::vector<Candidate> &candidates,
              const TransientInput         &transient,
              const CalibrationOptions     &o,
              std::ostream                 &log);

} // namespace shearband::calibration
