// The compare stage: fields.h5 against every prediction in a run directory ->
// summary.json (the DEM band and its steadiness, each model's errors and
// validation, the transfer scenes, the size study, the continuum's
// convergence), with compare.xmf for ParaView.
#include "compare/compare.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "calibration/laws.h"
#include "common/code_version.h"
#include "common/errors.h"
#include "common/fields_file.h"
#include "common/json_file.h"
#include "common/parameters.h"
#include "common/xdmf.h"
#include "compare/band_validation.h"
#include "compare/stage_values.h"

namespace shearband::pipeline
{

  namespace fs = std::filesystem;
  using nlohmann::json;

  namespace
  {

    // The highest height at which both have a band.
    int
    surface_index(const FieldsData &a, const FieldsData &b)
    {
      for (std::size_t k = std::min(a.band_z.size(), b.band_z.size()); k-- > 0;)
        if (std::isfinite(a.band_R_c[k]) && std::isfinite(b.band_R_c[k]))
          return int(k);
      return -1;
    }

    // The scene's averaging/block interval; fields without a readable scene
    // (e.g. from other tools) take the default.
    double
    block_interval(const ParameterTable &scene_parameters,
                   const FieldsData     &dem,
                   std::ostream         &out)
    {
      const double fallback = Scene{}.averaging.block_interval;
      if (dem.scene.empty())
        return fallback;
      try
        {
          return read_scene_from_string(scene_parameters,
                                        dem.scene,
                                        "fields.h5")
            .averaging.block_interval;
        }
      catch (const std::exception &e)
        {
          out << "shearband compare: the scene stored in fields.h5 does not "
                 "read here ("
              << e.what()
              << "); the steadiness uses the default block interval "
              << fallback << " s\n";
        }
      return fallback;
    }

  } // namespace

  std::string
  compare(const std::string    &dir,
          const ParameterTable &scene_parameters,
          std::ostream         &out)
  {
    const std::string fields_path = (fs::path(dir) / "fields.h5").string();
    if (!fs::exists(fields_path))
      throw InputError(dir,
                       "",
                       "no fields.h5 (run shearband dem or average first)");
    const FieldsData dem = read_fields(fields_path);
    // Predictions: DIR/predictions/MODEL/prediction.h5, or a single
    // DIR/prediction.h5.
    std::vector<std::pair<std::string, std::string>> predictions;
    const fs::path pdir = fs::path(dir) / "predictions";
    if (fs::is_directory(pdir))
      for (const auto &model : law::family_names())
        if (fs::exists(pdir / model / "prediction.h5"))
          predictions.emplace_back(model,
                                   (pdir / model / "prediction.h5").string());
    if (fs::exists(fs::path(dir) / "prediction.h5"))
      predictions.emplace_back("prediction",
                               (fs::path(dir) / "prediction.h5").string());
    // Without a prediction the summary holds the DEM's band and its steadiness
    // only.
    if (predictions.empty())
      out << "shearband compare: no prediction in " << dir
          << " (predictions/MODEL/prediction.h5 or prediction.h5): "
          << "the DEM band and its steadiness only\n";

    json s;
    s["scene"]  = {{"name", fs::path(dir).filename().string()},
                   {"geometry", dem.geometry},
                   {"R_i", dem.R_i},
                   {"R_s", dem.R_s},
                   {"R_o", dem.R_o},
                   {"H", dem.H},
                   {"Omega", dem.Omega},
                   {"d_mean", dem.d_mean}};
    s["source"] = {{"program", std::string("shearband ") + SHEARBAND_VERSION},
                   {"code", code_identity()},
                   {"date", now_utc()}};
    const double d = dem.d_mean;
    // Fenistein & van Hecke: (R_s - R_c)/R_s = (H/R_s)^(5/2) at the surface.
    s["fenistein_van_hecke_R_c_surface"] =
      dem.R_s * (1 - std::pow(dem.H / dem.R_s, 2.5));
    s["references"]["band"] = {
      "D. Fenistein, M. van Hecke, Wide shear zones in granular bulk flow, Nature 425, 256 (2003)",
      "D. Fenistein, J. W. van de Meent, M. van Hecke, Universal and wide shear zones in granular bulk flow, "
      "Phys. Rev. Lett. 92, 094301 (2004)"};
    for (const auto &model : law::family_names())
      s["references"]["models"][model] = law::model_references(model);
    s["dem"]["band"] = band_json(dem);
    s["dem"]["steadiness"] =
      steadiness_json(dem, block_interval(scene_parameters, dem, out));
    const json fill         = fill_height_json(dem);
    s["dem"]["fill_height"] = fill;
    if (!fill.value("matches", true))
      out << "shearband compare: WARNING: the DEM's packing fills "
          << 1e3 * fill["measured_m"].get<double>()
          << " mm, the scene's fill height (the continuum's cell) is "
          << 1e3 * dem.H
          << " mm: the predictions are for another cell than the DEM's "
             "(set particles/number to fill H)\n";
    const auto dem_summary = fs::path(dir) / "dem_summary.json";
    if (fs::exists(dem_summary))
      s["dem"]["run"] = read_json_file(dem_summary.string());
    s["dem"]["cost_curves"] = json::array({cost_curve_json(
      dem, s["scene"]["name"], s["dem"].value("run", json()))});
    for (const auto &key : {"samples", "blocks"})
      if (dem.numbers.count(key))
        s["dem"][key] = dem.numbers.at(key);
    if (fs::exists(fs::path(dir) / "stages.json"))
      {
        const json stages =
          read_json_file((fs::path(dir) / "stages.json").string());
        for (auto it = stages.begin(); it != stages.end(); ++it)
          s["stages"][it.key()] = {
            {"status", it.value().value("status", "")},
            {"wall_seconds", it.value().value("wall_seconds", 0.0)},
            {"message", it.value().value("message", "")}};
      }
    // ParaView: DIR/compare.xmf opens the DEM fields and every prediction side
    // by side.
    std::vector<FieldsData> predicted;
    predicted.reserve(predictions.size());
    std::vector<XdmfGrid> grids = {{"DEM", "fields.h5", &dem}};
    for (const auto &[model, path] : predictions)
      {
        predicted.push_back(read_fields(path));
        const FieldsData &p = predicted.back();
        if (p.r != dem.r ||
            p.z != dem.z) // both sides use averaging_grid: equal, not close
          throw InputError(
            path,
            "",
            "the prediction is not on the grid of fields.h5 (another scene or averaging grid?)");
        grids.push_back({model, fs::relative(path, dir).string(), &p});
        json m;
        m["file"] = path;
        m["band"] = band_json(p);
        for (const auto &key : {"newton_iterations",
                                "picard_iterations",
                                "continuation_steps",
                                "final_residual",
                                "n_dofs",
                                "solve_seconds",
                                "regularisation"})
          if (p.numbers.count(key))
            m["solver"][key] = p.numbers.at(key);
        const auto law = fs::path(dir) / "laws" / (model + ".json");
        if (fs::exists(law))
          {
            const json l     = read_json_file(law.string());
            m["parameters"]  = l.value("parameters", json::object());
            m["uncertainty"] = l.value("uncertainty", json::object());
            m["fit"]         = l.value("fit", json::object());
          }
        // Band differences per height (model - DEM), in particle diameters and
        // percent.
        json   dRc = json::array(), dW = json::array();
        double sum_rc = 0, sum_w = 0;
        int    heights = 0;
        for (std::size_t k = 0; k < dem.band_z.size() && k < p.band_z.size();
             ++k)
          {
            const bool both =
              std::isfinite(dem.band_R_c[k]) && std::isfinite(p.band_R_c[k]);
            dRc.push_back(both ? json((p.band_R_c[k] - dem.band_R_c[k]) / d) :
                                 json(nullptr));
            dW.push_back(both ? json((p.band_W[k] - dem.band_W[k]) / d) :
                                json(nullptr));
            if (both)
              {
                sum_rc += std::pow(p.band_R_c[k] - dem.band_R_c[k], 2);
                sum_w += std::pow(p.band_W[k] - dem.band_W[k], 2);
                ++heights;
              }
          }
        m["R_c_minus_dem_diameters"] = dRc;
        m["W_minus_dem_diameters"]   = dW;
        m["validation"]              = validation_json(dem, p);
        const auto coarser =
          fs::path(path).parent_path() / "coarser" / "prediction.h5";
        if (fs::exists(coarser))
          m["validation"].update(
            mesh_check_json(dem, p, read_fields(coarser.string())));
        targets_verdict(m["validation"]);
        if (heights > 0)
          {
            m["R_c_rms_error_diameters"] = std::sqrt(sum_rc / heights) / d;
            m["W_rms_error_diameters"]   = std::sqrt(sum_w / heights) / d;
          }
        const int k = surface_index(dem, p);
        if (k >= 0)
          {
            m["surface"] = {
              {"z", dem.band_z[k]},
              {"R_c_dem", dem.band_R_c[k]},
              {"R_c_model", p.band_R_c[k]},
              {"R_c_error_diameters", (p.band_R_c[k] - dem.band_R_c[k]) / d},
              {"R_c_error_percent",
               100 * (p.band_R_c[k] - dem.band_R_c[k]) / dem.band_R_c[k]},
              {"W_dem", dem.band_W[k]},
              {"W_model", p.band_W[k]},
              {"W_error_diameters", (p.band_W[k] - dem.band_W[k]) / d},
              {"W_error_percent",
               100 * (p.band_W[k] - dem.band_W[k]) / dem.band_W[k]}};
          }
        // Bin-wise omega/Omega error where the DEM has data below the fill
        // height.
        const auto &wd = dem.fields.at("omega_over_Omega");
        const auto &wp = p.fields.at("omega_over_Omega");
        // Also over the interior bins, at least 2 d from the walls, the bottom
        // and the surface (the calibration's selection rule): the figure the
        // validation targets are stated in.
        double sum2 = 0, worst = 0, interior2 = 0;
        int    bins = 0, interior = 0;
        for (std::size_t iz = 0; iz < dem.n_z(); ++iz)
          {
            if (dem.z[iz] > dem.H)
              continue;
            for (std::size_t ir = 0; ir < dem.n_r(); ++ir)
              {
                const std::size_t b = iz * dem.n_r() + ir;
                if (!std::isfinite(wd[b]) || !std::isfinite(wp[b]))
                  continue;
                const double e2 = (wp[b] - wd[b]) * (wp[b] - wd[b]);
                sum2 += e2;
                worst = std::max(worst, std::abs(wp[b] - wd[b]));
                ++bins;
                if (dem.r[ir] > dem.R_i + 2 * d &&
                    dem.r[ir] < dem.R_o - 2 * d && dem.z[iz] > 2 * d &&
                    dem.z[iz] < dem.H - 2 * d)
                  interior2 += e2, ++interior;
              }
          }
        m["omega_over_Omega_error"] = {
          {"rms", bins ? std::sqrt(sum2 / bins) : NAN},
          {"max", worst},
          {"bins", bins},
          {"rms_interior", interior ? std::sqrt(interior2 / interior) : NAN},
          {"bins_interior", interior}};
        s["models"][model] = m;
        char line[300];
        if (k >= 0)
          std::snprintf(
            line,
            sizeof line,
            "shearband compare: %-22s surface R_c %+.2f d (%+.1f %%), W %+.2f d (%+.1f %%); omega/Omega rms %.3f over %d bins\n",
            model.c_str(),
            m["surface"]["R_c_error_diameters"].get<double>(),
            m["surface"]["R_c_error_percent"].get<double>(),
            m["surface"]["W_error_diameters"].get<double>(),
            m["surface"]["W_error_percent"].get<double>(),
            bins ? std::sqrt(sum2 / bins) : NAN,
            bins);
        else
          std::snprintf(line,
                        sizeof line,
                        "shearband compare: %-22s no common band height\n",
                        model.c_str());
        out << line;
      }
    // Continuum cost against discretisation error: each mesh against the
    // finest.
    const auto convergence = fs::path(dir) / "convergence.json";
    if (fs::exists(convergence))
      {
        json        c      = read_json_file(convergence.string());
        const json *finest = nullptr;
        double      most   = -1;
        for (const auto &row : c["rows"])
          if (row.value("status", 1) == 0 && row.value("n_dofs", 0.0) > most)
            {
              most   = row.value("n_dofs", 0.0);
              finest = &row;
            }
        if (finest)
          {
            const FieldsData ref =
              read_fields((*finest)["file"].get<std::string>());
            for (auto &row : c["rows"])
              {
                if (row.value("status", 1) != 0)
                  continue;
                const FieldsData p =
                  read_fields(row["file"].get<std::string>());
                const int k = surface_index(ref, p);
                if (k >= 0)
                  {
                    row["R_c_error_percent"] =
                      100 * std::abs(p.band_R_c[k] - ref.band_R_c[k]) /
                      ref.band_R_c[k];
                    row["W_error_percent"] =
                      100 * std::abs(p.band_W[k] - ref.band_W[k]) /
                      ref.band_W[k];
                    row["surface_z"] = ref.band_z[k];
                  }
                double      sum2 = 0;
                int         n    = 0;
                const auto &a    = p.fields.at("omega_over_Omega");
                const auto &b    = ref.fields.at("omega_over_Omega");
                for (std::size_t q = 0; q < a.size(); ++q)
                  if (std::isfinite(a[q]) && std::isfinite(b[q]))
                    {
                      sum2 += (a[q] - b[q]) * (a[q] - b[q]);
                      ++n;
                    }
                row["omega_over_Omega_rms_error"] =
                  n ? std::sqrt(sum2 / n) : NAN;
                row.erase("band");
              }
            c["reference"] = {{"degree", (*finest)["degree"]},
                              {"refinements", (*finest)["refinements"]}};
          }
        s["continuum_convergence"] = c;
      }
    // Transfer scenes (calibrated here, predicted there): their model errors,
    // and for the same grid (another rotation rate) how far their DEM
    // omega/Omega is from ours.
    const fs::path tdir = fs::path(dir) / "transfer";
    if (fs::is_directory(tdir))
      for (const auto &entry : fs::directory_iterator(tdir))
        {
          const auto ts = entry.path() / "summary.json";
          if (!fs::exists(ts))
            continue;
          const json t = read_json_file(ts.string());
          json       e;
          e["H"]               = t["scene"]["H"];
          e["Omega"]           = t["scene"]["Omega"];
          e["dem_band"]        = t["dem"]["band"];
          e["dem_steadiness"]  = t["dem"].value("steadiness", json::object());
          e["dem_fill_height"] = t["dem"].value("fill_height", json::object());
          for (auto it = t["models"].begin(); it != t["models"].end(); ++it)
            e["models"][it.key()] = {
              {"surface", it.value().value("surface", json::object())},
              {"omega_over_Omega_error", it.value()["omega_over_Omega_error"]},
              {"validation", it.value().value("validation", json::object())},
              {"R_c_rms_error_diameters",
               it.value().value("R_c_rms_error_diameters", json(nullptr))},
              {"W_rms_error_diameters",
               it.value().value("W_rms_error_diameters", json(nullptr))}};
          const FieldsData other =
            read_fields((entry.path() / "fields.h5").string());
          if (other.r.size() == dem.r.size() &&
              other.z.size() == dem.z.size() &&
              std::abs(other.H - dem.H) < 1e-12)
            {
              const auto &a    = dem.fields.at("omega_over_Omega");
              const auto &b    = other.fields.at("omega_over_Omega");
              double      sum2 = 0;
              int         n    = 0;
              for (std::size_t q = 0; q < a.size(); ++q)
                if (std::isfinite(a[q]) && std::isfinite(b[q]))
                  {
                    sum2 += (a[q] - b[q]) * (a[q] - b[q]);
                    ++n;
                  }
              e["dem_omega_over_Omega_rms_vs_this_scene"] =
                n ? std::sqrt(sum2 / n) : NAN;
            }
          s["transfer"][entry.path().filename().string()] = e;
        }
    // The DEM size study (the same scene at other sector angles): cost and
    // band, for the report's DEM cost against the statistical error. A run here
    // counts only if its scene is this run's but for the sector angle: a
    // directory left from a run with other settings (another seed, fill, time)
    // is stale.
    const fs::path sdir = fs::path(dir) / "size";
    if (fs::is_directory(sdir))
      {
        const Scene this_scene =
          read_scene_from_string(scene_parameters,
                                 dem.scene,
                                 fields_path + " (scene)");
        std::vector<fs::directory_entry> entries(fs::directory_iterator(sdir),
                                                 fs::directory_iterator{});
        std::sort(entries.begin(),
                  entries.end()); // the cost curves in a stable order
        for (const auto &entry : entries)
          {
            const auto summary = entry.path() / "dem_summary.json",
                       fields  = entry.path() / "fields.h5";
            if (!fs::exists(summary) || !fs::exists(fields))
              continue;
            const FieldsData f = read_fields(fields.string());
            const Scene      size_scene =
              read_scene_from_string(scene_parameters,
                                     f.scene,
                                     fields.string() + " (scene)");
            Scene expected                 = this_scene;
            expected.geometry.sector_angle = size_scene.geometry.sector_angle;
            if (dem_values(scene_parameters, expected) !=
                dem_values(scene_parameters, size_scene))
              {
                out
                  << "shearband compare: " << entry.path().string()
                  << " left out of the size study: its scene differs from this run's in more than the sector angle\n";
                continue;
              }
            const json run = read_json_file(summary.string());
            s["dem_size_study"][entry.path().filename().string()] = {
              {"run", run},
              {"sector_angle_degrees", size_scene.geometry.sector_angle},
              {"band", band_json(f)}};
            s["dem"]["cost_curves"].push_back(
              cost_curve_json(f, entry.path().filename().string(), run));
          }
      }
    // The best model by the rms omega error.
    std::string best;
    double      best_error = INFINITY;
    for (auto it = s["models"].begin(); it != s["models"].end(); ++it)
      {
        const auto &e = it.value()["omega_over_Omega_error"]["rms"];
        if (e.is_number() && e.get<double>() < best_error)
          {
            best_error = e.get<double>();
            best       = it.key();
          }
      }
    s["best_model_by_omega_error"] = best;
    write_xdmf((fs::path(dir) / "compare.xmf").string(), grids);
    const std::string path = (fs::path(dir) / "summary.json").string();
    write_json_file(path, s);
    out << "shearband compare: " << path << "\n";
    return path;
  }

} // namespace shearband::pipeline
