#include "compare/band_validation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "common/scene.h"

namespace shearband::pipeline
{

  using nlohmann::json;

  namespace
  {

    // The middle element (the upper one of an even count); v not empty.
    double
    median(std::vector<double> v)
    {
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    }

    // The erf band of the mean omega/Omega of the time windows [from, to) of
    // `list`, with the standard errors of R_c and W from a jackknife over
    // consecutive blocks of `per_block` windows (blocks at least
    // averaging/block interval long, so that they are nearly independent).
    // Per-bin weights from a handful of blocks would be too noisy: their errors
    // understate the band's, so the fits are unweighted and the jackknife
    // carries the error.
    FieldsData
    window_band(const FieldsData               &dem,
                const std::vector<std::size_t> &list,
                std::size_t                     from,
                std::size_t                     to,
                std::size_t                     per_block)
    {
      const auto       &w      = dem.windows.at("omega_over_Omega");
      const std::size_t nb     = dem.n_r() * dem.n_z();
      const std::size_t blocks = (to - from) / per_block;
      // Block sums and counts per bin.
      std::vector<double> sum(blocks * nb, 0.0), count(blocks * nb, 0.0);
      for (std::size_t j = 0; j < blocks; ++j)
        for (std::size_t k = from + j * per_block;
             k < from + (j + 1) * per_block;
             ++k)
          for (std::size_t b = 0; b < nb; ++b)
            if (const double v = w[list[k] * nb + b]; std::isfinite(v))
              sum[j * nb + b] += v, count[j * nb + b] += 1;
      auto band_without = [&](std::size_t left_out) {
        FieldsData part;
        part.r = dem.r, part.z = dem.z;
        auto &mean = part.add("omega_over_Omega");
        for (std::size_t b = 0; b < nb; ++b)
          {
            double s = 0, n = 0;
            for (std::size_t j = 0; j < blocks; ++j)
              if (j != left_out)
                s += sum[j * nb + b], n += count[j * nb + b];
            if (n > 0)
              mean[b] = s / n;
          }
        part.fit_bands();
        return part;
      };
      FieldsData              all = band_without(blocks);
      std::vector<FieldsData> jack;
      if (blocks >= 2)
        for (std::size_t j = 0; j < blocks; ++j)
          jack.push_back(band_without(j));
      for (std::size_t k = 0; k < dem.n_z(); ++k)
        {
          double rc = 0, wd = 0, rc2 = 0, w2 = 0;
          bool   ok = !jack.empty() && std::isfinite(all.band_R_c[k]);
          for (const auto &f : jack)
            ok = ok && std::isfinite(f.band_R_c[k]);
          if (!ok)
            {
              all.band_R_c[k] = all.band_W[k] = all.band_R_c_stderr[k] =
                all.band_W_stderr[k]          = NAN;
              continue;
            }
          for (const auto &f : jack)
            rc += f.band_R_c[k], wd += f.band_W[k];
          rc /= double(blocks), wd /= double(blocks);
          for (const auto &f : jack)
            rc2 += std::pow(f.band_R_c[k] - rc, 2),
              w2 += std::pow(f.band_W[k] - wd, 2);
          all.band_R_c_stderr[k] = std::sqrt((blocks - 1.0) / blocks * rc2);
          all.band_W_stderr[k]   = std::sqrt((blocks - 1.0) / blocks * w2);
        }
      return all;
    }

  } // namespace

  // The validation figures: R_c and W of the prediction against the DEM's, rms
  // over the heights 0.2 H <= z <= H - 2 d (away from the slit's singularity
  // and the dilated surface), in particle diameters and in percent of W, with
  // the DEM's own median standard errors.
  json
  validation_json(const FieldsData &dem, const FieldsData &p)
  {
    const double        d   = dem.d_mean;
    double              rc2 = 0, w2 = 0;
    std::vector<double> rc_se, w_se;
    int                 n = 0;
    for (std::size_t k = 0; k < dem.band_z.size() && k < p.band_z.size(); ++k)
      {
        const double z = dem.band_z[k];
        if (z < 0.2 * dem.H || z > dem.H - 2 * d)
          continue;
        if (!std::isfinite(dem.band_R_c[k]) || !std::isfinite(p.band_R_c[k]) ||
            !(dem.band_W[k] > 0))
          continue;
        rc2 += std::pow((p.band_R_c[k] - dem.band_R_c[k]) / d, 2);
        w2 += std::pow((p.band_W[k] - dem.band_W[k]) / dem.band_W[k], 2);
        if (k < dem.band_R_c_stderr.size() &&
            std::isfinite(dem.band_R_c_stderr[k]))
          rc_se.push_back(dem.band_R_c_stderr[k] / d);
        if (k < dem.band_W_stderr.size() && std::isfinite(dem.band_W_stderr[k]))
          w_se.push_back(100 * dem.band_W_stderr[k] / dem.band_W[k]);
        ++n;
      }
    auto median_or_null = [](const std::vector<double> &v) {
      return v.empty() ? json(nullptr) : json(median(v));
    };
    if (n == 0)
      return {{"heights", 0}, {"range", "0.2 H <= z <= H - 2 d"}};
    return {{"heights", n},
            {"range", "0.2 H <= z <= H - 2 d"},
            {"R_c_rms_diameters", std::sqrt(rc2 / n)},
            {"W_rms_percent", 100 * std::sqrt(w2 / n)},
            {"dem_R_c_stderr_median_diameters", median_or_null(rc_se)},
            {"dem_W_stderr_median_percent", median_or_null(w_se)}};
  }

  json
  mesh_check_json(const FieldsData &dem,
                  const FieldsData &fine,
                  const FieldsData &coarse)
  {
    const double d   = dem.d_mean;
    double       rc2 = 0, w2 = 0;
    int          n = 0;
    for (std::size_t k = 0; k < fine.band_z.size() && k < coarse.band_z.size();
         ++k)
      {
        const double z = fine.band_z[k];
        if (z < 0.2 * dem.H || z > dem.H - 2 * d)
          continue;
        if (!std::isfinite(fine.band_R_c[k]) ||
            !std::isfinite(coarse.band_R_c[k]) || !(fine.band_W[k] > 0))
          continue;
        rc2 += std::pow((fine.band_R_c[k] - coarse.band_R_c[k]) / d, 2);
        w2 += std::pow((fine.band_W[k] - coarse.band_W[k]) / fine.band_W[k], 2);
        ++n;
      }
    if (n == 0)
      return {{"W_mesh_note", "no common band height on the two meshes"}};
    const double change = 100 * std::sqrt(w2 / n);
    return {
      {"W_mesh_change_percent", change},
      {"R_c_mesh_change_diameters", std::sqrt(rc2 / n)},
      {"W_mesh_converged", change <= 10.0},
      {"W_mesh_note",
       "rms over the validation heights of the band against the same law on the mesh refined "
       "once less; W is not converged in the mesh above a 10 % change"}};
  }

  void
  targets_verdict(json &v)
  {
    if (!v.contains("R_c_rms_diameters"))
      return;
    const double rc     = v["R_c_rms_diameters"].get<double>(),
                 w      = v["W_rms_percent"].get<double>();
    const bool mesh_set = v.value("W_mesh_converged", true) == false;
    auto       g3       = [](double x) {
      char b[32];
      std::snprintf(b, sizeof b, "%.3g", x);
      return std::string(b);
    };
    std::string why;
    if (rc > 0.5)
      why += "R_c rms " + g3(rc) + " d > 0.5 d";
    if (mesh_set)
      why += std::string(why.empty() ? "" : "; ") + "W is set by the mesh";
    else if (w > 10)
      why +=
        std::string(why.empty() ? "" : "; ") + "W rms " + g3(w) + " % > 10 %";
    v["targets"] =
      "R_c rms <= 0.5 d and W rms <= 10 % (W converged in the mesh)";
    v["meets_targets"] = why.empty();
    if (!why.empty())
      v["misses_targets_by"] = why;
  }

  json
  fill_height_json(const FieldsData &dem)
  {
    json              out = {{"nominal_m", dem.H}};
    const std::size_t nr = dem.n_r(), nz = dem.n_z();
    if (!dem.fields.count("density") || nz < 2 || nr == 0 || !(dem.H > 0) ||
        !(dem.d_mean > 0))
      {
        out["status"] = "not measured: no density field on a grid of 2 or "
                        "more heights, or no H or d";
        return out;
      }
    // The ring-area mean density of each height (an empty bin holds none).
    const auto         &rho = dem.fields.at("density");
    std::vector<double> profile(nz, 0.0);
    for (std::size_t iz = 0; iz < nz; ++iz)
      {
        double sum = 0, weight = 0;
        for (std::size_t ir = 0; ir < nr; ++ir)
          {
            const double v = rho[iz * nr + ir];
            sum += (std::isfinite(v) ? v : 0.0) * dem.r[ir];
            weight += dem.r[ir];
          }
        profile[iz] = weight > 0 ? sum / weight : 0.0;
      }
    // The bulk: the median over 0.2 H to 0.6 H, clear of the bottom's bumps
    // and of the dilated surface.
    std::vector<double> bulk_rows;
    for (std::size_t iz = 0; iz < nz; ++iz)
      if (dem.z[iz] >= 0.2 * dem.H && dem.z[iz] <= 0.6 * dem.H)
        bulk_rows.push_back(profile[iz]);
    if (bulk_rows.empty())
      {
        out["status"] = "not measured: no bin between 0.2 H and 0.6 H";
        return out;
      }
    const double bulk = median(bulk_rows);
    if (!(bulk > 0))
      {
        out["status"] = "not measured: no material between 0.2 H and 0.6 H";
        return out;
      }
    // A bin's density is its volume's mean: from the bottom of the last bin at
    // 90 % of the bulk or more (counted up from 0.2 H), the surface lies as
    // high as the filled fraction of that bin and of those above says. Exact
    // for a flat surface over a uniform bulk.
    const double h = dem.z[1] - dem.z[0];
    std::size_t  k = 0;
    while (k + 1 < nz && dem.z[k] < 0.2 * dem.H)
      ++k;
    while (k + 1 < nz && profile[k + 1] >= 0.9 * bulk)
      ++k;
    double surface = dem.z[k] - 0.5 * h;
    for (std::size_t iz = k; iz < nz; ++iz)
      surface += h * std::min(1.0, profile[iz] / bulk);
    const double difference     = (surface - dem.H) / dem.d_mean;
    out["measured_m"]           = surface;
    out["difference_diameters"] = difference;
    out["bulk_density"]         = bulk;
    out["matches"]              = std::abs(difference) <= 0.5;
    out["method"] =
      "from the bottom of the last bin at 90 % or more of the bulk density (the "
      "median of the ring-area mean density over 0.2 H to 0.6 H) up, the "
      "filled fraction of that bin and of those above; matches: within 0.5 d of H";
    out["status"] = "ok";
    return out;
  }

  // Is the band steady over the averaging interval? The time windows (/windows)
  // inside it are split into a first and a second half; each half's band is
  // fitted to its mean omega/Omega, with standard errors from a jackknife over
  // blocks of averaging/block interval. The drift (second - first) of R_c and W
  // over the validation heights, against its standard error. The history (bands
  // of successive chunks of 4 blocks from the shear start) shows how it got
  // there.
  json
  steadiness_json(const FieldsData &dem, double block_interval)
  {
    const auto   it = dem.windows.find("omega_over_Omega");
    const double t0 = dem.numbers.count("averaging_start_time") ?
                        dem.numbers.at("averaging_start_time") :
                        NAN;
    const double t1 = dem.numbers.count("averaging_end_time") ?
                        dem.numbers.at("averaging_end_time") :
                        NAN;
    if (it == dem.windows.end() || !std::isfinite(t0) || !std::isfinite(t1) ||
        dem.window_time.size() < 2)
      return {
        {"status",
         "no /windows/omega_over_Omega or no averaging interval in fields.h5"}};
    // Windows per block: the block interval over the window length.
    const double      window    = dem.window_time[1] - dem.window_time[0];
    const std::size_t per_block = std::max<std::size_t>(
      1, std::size_t(std::ceil(block_interval / window - 1e-6)));
    std::vector<std::size_t> inside, all(dem.window_time.size());
    for (std::size_t w = 0; w < dem.window_time.size(); ++w)
      {
        all[w] = w;
        if (dem.window_time[w] >= t0 && dem.window_time[w] <= t1)
          inside.push_back(w);
      }
    const std::size_t half = inside.size() / 2;
    if (half < 2 * per_block)
      return {
        {"status",
         "fewer than 2 blocks of averaging/block interval in each half of the averaging interval"}};
    const FieldsData a = window_band(dem, inside, 0, half, per_block);
    const FieldsData b = window_band(dem, inside, half, 2 * half, per_block);
    const double     d = dem.d_mean;
    auto             validation_height = [&](std::size_t k) {
      return dem.z[k] >= 0.2 * dem.H && dem.z[k] <= dem.H - 2 * d;
    };
    json   heights = json::array();
    double sum_rc = 0, sum_w = 0, z_rc = 0, z_w = 0, var_rc = 0, var_w = 0;
    int    n = 0, moving = 0;
    for (std::size_t k = 0; k < dem.n_z(); ++k)
      {
        if (!validation_height(k) || !std::isfinite(a.band_R_c[k]) ||
            !std::isfinite(b.band_R_c[k]))
          continue;
        const double drc = b.band_R_c[k] - a.band_R_c[k],
                     dw  = b.band_W[k] - a.band_W[k];
        const double se_rc =
          std::hypot(a.band_R_c_stderr[k], b.band_R_c_stderr[k]);
        const double se_w = std::hypot(a.band_W_stderr[k], b.band_W_stderr[k]);
        const double w_mean = 0.5 * (a.band_W[k] + b.band_W[k]);
        sum_rc += drc / d, sum_w += dw / w_mean;
        var_rc += std::pow(se_rc / d, 2), var_w += std::pow(se_w / w_mean, 2);
        z_rc += std::abs(drc) / se_rc, z_w += std::abs(dw) / se_w;
        moving += std::abs(drc) > 2 * se_rc || std::abs(dw) > 2 * se_w;
        heights.push_back({{"z", dem.z[k]},
                           {"R_c_drift_diameters", drc / d},
                           {"R_c_drift_stderr_diameters", se_rc / d},
                           {"W_drift_percent", 100 * dw / w_mean},
                           {"W_drift_stderr_percent", 100 * se_w / w_mean}});
        ++n;
      }
    if (n == 0)
      return {{"status", "no band in both halves of the averaging interval"}};
    // Steady: the mean drift over the heights is within the validation targets
    // (0.5 d in R_c, 10 % in W) at two standard errors. For a band that moves
    // at a constant rate, the drift between the halves equals the offset of the
    // interval's mean band from its final one.
    const double drift_rc = sum_rc / n, drift_w = sum_w / n;
    const double se_drift_rc = std::sqrt(var_rc) / n,
                 se_drift_w  = std::sqrt(var_w) / n;
    const double tol_rc = 0.5, tol_w = 0.10;
    const bool   steady = std::abs(drift_rc) + 2 * se_drift_rc <= tol_rc &&
                        std::abs(drift_w) + 2 * se_drift_w <= tol_w;
    // History: chunks of 4 blocks from the shear start; the mean band over the
    // validation heights that have a band in every chunk.
    const std::size_t       chunk = 4 * per_block;
    std::vector<FieldsData> chunks;
    json                    times = json::array();
    for (std::size_t k0 = 0; k0 + chunk <= all.size(); k0 += chunk)
      {
        chunks.push_back(window_band(dem, all, k0, k0 + chunk, per_block));
        times.push_back(
          0.5 * (dem.window_time[k0] + dem.window_time[k0 + chunk - 1]));
      }
    std::vector<std::size_t> common;
    for (std::size_t k = 0; k < dem.n_z(); ++k)
      {
        bool everywhere = validation_height(k) && !chunks.empty();
        for (const auto &c : chunks)
          everywhere = everywhere && std::isfinite(c.band_R_c[k]);
        if (everywhere)
          common.push_back(k);
      }
    json history = {{"time", times},
                    {"chunk_seconds", chunk * window},
                    {"heights", common.size()}};
    if (!common.empty())
      {
        json rc = json::array(), w = json::array();
        for (const auto &c : chunks)
          {
            double sr = 0, sw = 0;
            for (const auto k : common)
              sr += c.band_R_c[k], sw += c.band_W[k];
            rc.push_back(sr / common.size()), w.push_back(sw / common.size());
          }
        history["R_c_mean"] = rc, history["W_mean"] = w;
        json z = json::array();
        for (const auto k : common)
          z.push_back(dem.z[k]);
        history["z"] = z;
      }
    return {
      {"method",
       "erf band of the first and the second half of the time windows in the averaging interval "
       "(stderr: jackknife over blocks of averaging/block interval); drift = second - first, over "
       "0.2 H <= z <= H - 2 d"},
      {"windows", 2 * half},
      {"windows_per_block", per_block},
      {"mean_R_c_drift_diameters", drift_rc},
      {"mean_R_c_drift_stderr_diameters", se_drift_rc},
      {"mean_W_drift_percent", 100 * drift_w},
      {"mean_W_drift_stderr_percent", 100 * se_drift_w},
      {"mean_abs_z_R_c", z_rc / n},
      {"mean_abs_z_W", z_w / n},
      {"heights_drifting_beyond_2_stderr", moving},
      {"heights", n},
      {"steady", steady},
      {"drift_within_2_stderr",
       std::abs(drift_rc) <= 2 * se_drift_rc &&
         std::abs(drift_w) <= 2 * se_drift_w},
      {"steady_rule",
       "|mean drift| + 2 stderr <= 0.5 d in R_c and 10 % in W (the validation targets)"},
      {"per_height", heights},
      {"history", history}};
  }

  json
  cost_curve_json(const FieldsData  &dem,
                  const std::string &label,
                  const json        &run)
  {
    json         curve = {{"label", label}, {"rows", json::array()}};
    const auto   it    = dem.windows.find("omega_over_Omega");
    const double t0    = dem.numbers.count("averaging_start_time") ?
                           dem.numbers.at("averaging_start_time") :
                           NAN;
    if (it == dem.windows.end() || !std::isfinite(t0) ||
        dem.window_time.size() < 2 || !run.is_object())
      {
        curve["status"] =
          "no /windows/omega_over_Omega, no averaging start time or no dem_summary.json";
        return curve;
      }
    const double d   = dem.d_mean;
    std::size_t  top = dem.n_z();
    for (std::size_t k = 0; k < dem.n_z(); ++k)
      if (dem.z[k] <= dem.H - 2 * d)
        top = k;
    if (top == dem.n_z())
      {
        curve["status"] = "no height at least 2 d below the surface";
        return curve;
      }
    std::vector<std::size_t> use;
    for (std::size_t w = 0; w < dem.window_time.size(); ++w)
      if (dem.window_time[w] >= t0)
        use.push_back(w);
    const double particles = run.value("mobile_particles", 0.0),
                 rate      = run.value("particle_steps_per_second", 0.0);
    const double dt        = run.value("time_step", 0.0);
    const double window    = dem.numbers.count("window_interval") ?
                               dem.numbers.at("window_interval") :
                               dem.window_time[1] - dem.window_time[0];
    curve["particles"]     = particles;
    curve["z"]             = dem.z[top];
    const std::size_t nr   = dem.n_r();
    // The band at the height `top` of the mean omega/Omega of windows use[from,
    // to).
    auto group_band = [&](std::size_t from, std::size_t to) {
      FieldsData part;
      part.r = dem.r, part.z = {dem.z[top]};
      auto &mean = part.add("omega_over_Omega");
      for (std::size_t ir = 0; ir < nr; ++ir)
        {
          double sum = 0, n = 0;
          for (std::size_t k = from; k < to; ++k)
            if (const double v =
                  it->second[(use[k] * dem.n_z() + top) * nr + ir];
                std::isfinite(v))
              sum += v, n += 1;
          if (n > 0)
            mean[ir] = sum / n;
        }
      part.fit_bands();
      return std::pair<double, double>{part.band_R_c[0], part.band_W[0]};
    };
    auto sample_std = [](const std::vector<double> &x) {
      double mean = 0, var = 0;
      for (const double v : x)
        mean += v / x.size();
      for (const double v : x)
        var += (v - mean) * (v - mean) / (x.size() - 1);
      return std::sqrt(var);
    };
    std::size_t last_groups = 0;
    for (std::size_t m = 1; m <= use.size() / 2; ++m)
      {
        const std::size_t groups = use.size() / m;
        if (groups < 2 || groups == last_groups)
          continue;
        last_groups = groups;
        std::vector<double> rc, w;
        for (std::size_t g = 0; g < groups; ++g)
          {
            const auto [c, width] = group_band(g * m, (g + 1) * m);
            if (std::isfinite(c))
              rc.push_back(c), w.push_back(width);
          }
        if (rc.size() < 2)
          continue;
        const double simulated = m * window;
        curve["rows"].push_back(
          {{"m", m},
           {"groups", groups},
           {"fitted", rc.size()},
           {"simulated_s", simulated},
           {"wall_s",
            dt > 0 && rate > 0 ? simulated / dt * particles / rate : NAN},
           {"sigma_R_c_d", sample_std(rc) / d},
           {"sigma_W_d", sample_std(w) / d}});
      }
    return curve;
  }

  // The band fit of a fields file as JSON arrays (null where no band was
  // fitted).
  nlohmann::json
  band_json(const FieldsData &f)
  {
    auto arr = [](const std::vector<double> &v) {
      json a = json::array();
      for (double x : v)
        a.push_back(std::isfinite(x) ? json(x) : json(nullptr));
      return a;
    };
    return {{"z", arr(f.band_z)},
            {"R_c", arr(f.band_R_c)},
            {"W", arr(f.band_W)},
            {"R_c_stderr", arr(f.band_R_c_stderr)},
            {"W_stderr", arr(f.band_W_stderr)},
            {"residual", arr(f.band_residual)}};
  }


} // namespace shearband::pipeline
