// The stress calibration's candidate laws: the selected bins as the fits read
// them, every law family fitted to them, and the choice among the fits.
// Internal to calibration/ (calibrate.cc is the orchestrator).
#pragma once

#include <nlohmann/json.hpp>

#include <ostream>
#include <string>
#include <vector>

#include "calibration/calibrate.h"
#include "calibration/fit_models.h"
#include "calibration/laws.h"
#include "calibration/least_squares.h"
#include "calibration/selection.h"
#include "common/fields_file.h"

namespace shearband::calibration
{

  // The selected bins as the fits read them.
  struct CalibrationBins
  {
    FitData             data;     // strain rate, pressure, I per bin
    std::vector<double> mu, a, w; // stress ratio, anisotropy, mu weight
    std::vector<double> a_mohr;  // the anisotropy as the Mohr-circle radius / p
    std::string         weights; // how w was chosen, in words
    double              rest = 0; // strain rate at or below which a bin rests
    bool rate_data = false; // the moving bins span a range of strain rates
    std::size_t
    size() const
    {
      return mu.size();
    }
  };

  // The fit inputs of SEL's bins (strain rate, pressure, I, with particles of
  // diameter D_MEAN and density RHO_P), their mu into MU and its weights into
  // W: 1 / mu_stderr^2, or 1 when the selection has no mu_stderr.
  FitData
  fit_data(const Selection     &sel,
           double               d_mean,
           double               rho_p,
           std::vector<double> &mu,
           std::vector<double> &w);

  // The first parameter of MODEL's law, named in refusals.
  std::string
  first_parameter(const std::string &model);

  // SEL's bins for the fits. Refuses (InputError naming the parameter that
  // cannot be identified) too few bins, and for a rate-dependent model asked
  // for (or none asked for) bins all at rest or at one strain rate.
  CalibrationBins
  calibration_bins(const FieldsData         &fields,
                   const Selection          &sel,
                   const CalibrationOptions &o,
                   const std::string        &file);

  // One fitted candidate law.
  struct Candidate
  {
    std::string    model, form, status = "ok";
    FitResult      fit;
    law::Law       law;
    nlohmann::json yield_forms =
      nlohmann::json::array(); // the forms tried, with their AIC
    nlohmann::json extra =
      nlohmann::json::object(); // fixed parameters and notes
    std::string weights;        // "" = the mu weights of the file
    bool
    ok() const
    {
      return status == "ok";
    }
  };

  // Every family of law::stress_family_names() and nonlocal_fluidity, fitted or
  // with the reason it was not, one log line each.
  std::vector<Candidate>
  fit_candidates(const FieldsData         &fields,
                 const Selection          &sel,
                 const CalibrationBins    &bins,
                 const CalibrationOptions &o,
                 std::ostream             &log);

  // The candidate the document is about: --model, else the lowest cv_rmse of
  // the mu families, else (none cross-validated) the lowest AIC.
  struct Choice
  {
    const Candidate *chosen = nullptr;
    std::string      best_by_cv;
    bool             by_aic = false;
  };
  // Throws InputError naming the chosen model's first parameter when it (or
  // every model) could not be fitted.
  Choice
  choose_candidate(const std::vector<Candidate> &candidates,
                   const CalibrationOptions     &o,
                   const std::string            &file);

  nlohmann::json
  candidate_json(const Candidate &c, const std::string &weights);

} // namespace shearband::calibration
