// fields.h5 -> law.json (DESIGN.md §4, §6; issue #4). `shearband calibrate` is
// a thin wrapper over calibrate_file.
//
//   1. select the bins (selection.h) and refuse data that cannot identify a
//   parameter
//      (too few bins, all at rest, one strain rate only: InputError naming
//      parameters/NAME and the reason);
//   2. fit every law family to mu(gamma_dot, p) by weighted least squares
//   (weights
//      1/mu_stderr^2 when the file has mu_stderr for every selected bin, else
//      equal), the yield-surface form of stretched_exponential and
//      rate_independent chosen by AIC (rate_independent on the flowing bins
//      only: its mu_max(p) is the yield value); k-fold cross-validated RMSE for
//      each; the best model by the held-out error (or the one asked for);
//      nonlocal_fluidity (mu_s, b, A) from the fluidity equation at the bins
//      with a finite-difference Laplacian of g = gamma_dot / mu, a candidate
//      whose residual is not in mu, so chosen only by --model;
//   3. the seed's claims (§4) as numbers: the upper envelope a_max(p) of the
//   anisotropy
//      (quantile regression, forms by AIC), the fraction of bins with a above
//      mu_macro (the upper envelope of mu), the lower envelope of a against
//      gamma_dot (quantile regression with the stretched exponential), the
//      implied shear path, the evolution law from /transient windows (CVODES +
//      Gauss-Newton), sigma_rz against |tau|;
//   4. law.json, written to a temporary file and renamed.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <iosfwd>
#include <string>

#include "calibration/evolution.h"
#include "calibration/selection.h"
#include "common/fields_file.h"

namespace shearband::calibration
{

  struct CalibrationOptions
  {
    SelectionOptions selection;
    std::string      model;     // "" = the best by cross-validated RMSE
    int              folds = 5; // k of the k-fold cross-validation
    double tau_upper = 0.95; // quantile of the upper envelopes (yield surface)
    double tau_lower = 0.05; // quantile of the lower envelope of a(gamma_dot)
    int    bootstrap = 100;  // replicates for the quantile-fit intervals
    std::size_t min_bins = 10; // fewer selected bins: InputError
    std::size_t min_stencil_bins =
      10; // nonlocal_fluidity: fewer bins with a Laplacian of g name A
    double rest_strain_rate =
      NAN; // 1/s; NaN: 1e-6 |Omega| (bins at or below are at rest)
    double flowing_fraction =
      0.1; // rate_independent is fitted to the bins with a strain rate
           // above this fraction of the band's (95th percentile)
    double shearing_time =
      NAN; // s since the shear started, at the end of the averaging
           // (for the shear path); the file's averaging_end_time wins
    std::string program = "shearband calibrate";
  };

  // The /transient group of a fields file (calibration/README.md): present or
  // not, and why.
  struct TransientInput
  {
    bool          present = false;
    TransientData data;
    std::string   status; // "missing: ..." when not present
  };
  TransientInput
  read_transient(const std::string &path);

  // What a calibration reads from FIELDS_PATH: the fields, the /transient (or
  // /windows) series, and OPTIONS with the shearing time from the file's
  // averaging_end_time (which wins).
  struct CalibrationInput
  {
    FieldsData         fields;
    TransientInput     transient;
    CalibrationOptions options;
  };
  CalibrationInput
  read_calibration_input(const std::string        &fields_path,
                         const CalibrationOptions &options);

  // The whole law.json document. FILE names the fields file in errors and in
  // "source".
  nlohmann::json
  calibrate(const FieldsData         &fields,
            const TransientInput     &transient,
            const CalibrationOptions &options,
            const std::string        &file,
            std::ostream             &log);

  // Reads FIELDS_PATH, calibrates, writes LAW_PATH atomically (LAW_PATH.tmp +
  // rename).
  nlohmann::json
  calibrate_file(const std::string        &fields_path,
                 const std::string        &law_path,
                 const CalibrationOptions &options,
                 std::ostream             &log);

} // namespace shearband::calibration
