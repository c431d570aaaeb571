// shearband calibrate: fields.h5 -> law.json. The orchestrator: select the
// bins, fit every family (candidates.*), choose, measure the seed's claims
// (claims.*), write the document.
#include "calibration/calibrate.h"

#include <cmath>
#include <ostream>
#include <variant>

#include "calibration/candidates.h"
#include "calibration/claims.h"
#include "calibration/fit_json.h"
#include "calibration/laws.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"
#include "common/json_file.h"

namespace shearband::calibration
{
  namespace
  {

    using nlohmann::json;

    // law.json: the chosen law with its parameters, intervals and fit, every
    // candidate, the claims, and where it came from.
    json
    law_document(const FieldsData             &fields,
                 const Selection              &sel,
                 const CalibrationBins        &bins,
                 const std::vector<Candidate> &candidates,
                 const Choice                 &choice,
                 const SeedClaims             &claims,
                 const CalibrationOptions     &o,
                 const std::string            &file,
                 std::ostream                 &log)
    {
      const Candidate *chosen = choice.chosen;
      law::Law         law    = chosen->law;
      if (auto *s = std::get_if<law::StretchedExponential>(&law))
        s->beta = claims.beta;
      json parameters = law::parameters_to_json(law);
      parameters["d"] = fields.d_mean;
      if (fields.rho_p > 0)
        parameters["rho_p"] = fields.rho_p;
      json uncertainty = uncertainty_json(chosen->fit);
      if (chosen->model == "stretched_exponential")
        {
          if (claims.evolution_fitted)
            uncertainty["beta"] =
              claims.claims["5_evolution"]["uncertainty"]["beta"];
          else
            uncertainty["beta"] = {
              {"status",
               "not calibrated (beta = 0): " +
                 claims.claims["5_evolution"]["status"].get<std::string>()}};
        }
      json cands = json::array();
      for (const auto &c : candidates)
        cands.push_back(candidate_json(c, bins.weights));
      json selection = {{"used", bins.size()},
                        {"total", sel.total},
                        {"rejected", sel.rejected},
                        {"wall_distance_d", o.selection.wall_distance},
                        {"surface_distance_d", o.selection.surface_distance},
                        {"min_samples", o.selection.min_samples},
                        {"pressure_floor_Pa", sel.pressure_floor},
                        {"rest_strain_rate", bins.rest},
                        {"weights", bins.weights}};
      json fit =
        fit_json(chosen->fit,
                 chosen->weights.empty() ? bins.weights : chosen->weights);
      fit["selected_by"] =
        !o.model.empty() ? "--model" :
        choice.by_aic ? "lowest aic (no candidate could be cross-validated)" :
                        "lowest cv_rmse (" + std::to_string(o.folds) + "-fold)";
      fit["best_by_cv"] = choice.best_by_cv;
      for (const auto &[k, v] : chosen->extra.items())
        fit[k] = v; // fixed parameters, the flowing bins
      log << "shearband calibrate: model " << chosen->model << " ("
          << fit["selected_by"].get<std::string>() << "), fitted to "
          << chosen->fit.n << " of " << bins.size() << " selected bins\n";
      return {{"model", chosen->model},
              {"references", law::model_references(chosen->model)},
              {"parameters", parameters},
              {"uncertainty", uncertainty},
              {"fit", fit},
              {"candidates", cands},
              {"claims", claims.claims},
              {"source",
               {{"program", o.program},
                {"fields", file},
                {"fields_source", fields.source},
                {"geometry", fields.geometry},
                {"coordinates", fields.coordinates},
                {"selection", selection}}}};
    }

  } // namespace

  json
  calibrate(const FieldsData         &fields,
            const TransientInput     &transient,
            const CalibrationOptions &o,
            const std::string        &file,
            std::ostream             &log)
  {
    if (!o.model.empty())
      law::check_family(o.model, file, "--model");
    const Selection sel = select_bins(fields, o.selection, file);
    log << "shearband calibrate: " << sel.report() << "\n";
    const CalibrationBins        bins = calibration_bins(fields, sel, o, file);
    const std::vector<Candidate> candidates =
      fit_candidates(fields, sel, bins, o, log);
    const Choice     choice = choose_candidate(candidates, o, file);
    const SeedClaims claims =
      seed_claims(fields, sel, bins, candidates, transient, o, log);
    return law_document(
      fields, sel, bins, candidates, choice, claims, o, file, log);
  }

  CalibrationInput
  read_calibration_input(const std::string        &fields_path,
                         const CalibrationOptions &options)
  {
    CalibrationInput in{read_fields(fields_path),
                        read_transient(fields_path),
                        options};
    Hdf5File         f(fields_path, Hdf5File::Mode::read);
    if (f.has_attribute("averaging_end_time"))
      in.options.shearing_time = f.read_attribute_double("averaging_end_time");
    return in;
  }

  json
  calibrate_file(const std::string        &fields_path,
                 const std::string        &law_path,
                 const CalibrationOptions &options,
                 std::ostream             &log)
  {
    const CalibrationInput in = read_calibration_input(fields_path, options);
    const json             document =
      calibrate(in.fields, in.transient, in.options, fields_path, log);
    write_json_file(law_path, document);
    log << "shearband calibrate: wrote " << law_path << "\n";
    return document;
  }

} // namespace shearband::calibration
