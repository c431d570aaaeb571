#!/usr/bin/python3
"""The validation report of a shearband run directory (issue #6).

  /usr/bin/python3 scripts/report.py DIR

Reads DIR/summary.json (shearband compare), DIR/fields.h5, the predictions it
names and DIR/laws/*.json; writes DIR/report/index.html with PNG figures beside
it (self-contained folder). Needs Debian's python3-matplotlib, -h5py, -numpy.
"""
import datetime
import html
import json
import os
import platform
import sys

import h5py
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_fields(path):
    with h5py.File(path, "r") as f:
        d = {"r": f["grid/r"][:], "z": f["grid/z"][:], "fields": {k: f["fields"][k][:] for k in f["fields"]}}
        d["band"] = {k: f["band"][k][:] for k in f["band"]} if "band" in f else {}
        d["windows"] = {k: f["windows"][k][:] for k in f["windows"]} if "windows" in f else {}
        d["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
    return d


def erf_profile(r, rc, w):
    from math import erf
    return np.array([0.5 + 0.5 * erf((x - rc) / w) for x in r])


def fit_band(r, y):
    """Least-squares erf fit (Gauss-Newton from a bracketing start) for the cost figure."""
    ok = np.isfinite(y)
    r, y = r[ok], y[ok]
    if len(r) < 4 or y.min() > 0.4 or y.max() < 0.6:
        return np.nan, np.nan
    rc, w = r[np.argmin(np.abs(y - 0.5))], 0.1 * (r[-1] - r[0])
    from math import erf, exp, pi, sqrt
    for _ in range(50):
        t = (r - rc) / w
        f = np.array([0.5 + 0.5 * erf(x) for x in t]) - y
        g = np.array([exp(-x * x) / sqrt(pi) for x in t])
        J = np.stack([-g / w, -g * t / w], axis=1)
        step, *_ = np.linalg.lstsq(J, -f, rcond=None)
        rc, w = rc + step[0], abs(w + step[1])
        if abs(step[0]) < 1e-12 and abs(step[1]) < 1e-12:
            break
    if not (r[0] <= rc <= r[-1]) or not (0 < w < r[-1] - r[0]):
        return np.nan, np.nan  # no band inside the cell (a failed fit, not a result)
    return rc, w


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    run = sys.argv[1]
    summary = json.load(open(os.path.join(run, "summary.json")))
    dem = read_fields(os.path.join(run, "fields.h5"))
    out = os.path.join(run, "report")
    os.makedirs(out, exist_ok=True)
    models = summary.get("models") or {}
    preds = {m: read_fields(v["file"]) for m, v in models.items()}
    laws = {}
    for m in models:
        p = os.path.join(run, "laws", m + ".json")
        if os.path.exists(p):
            laws[m] = json.load(open(p))
    best_law = os.path.join(run, "law.json")
    best_law_model, best_law_rule = "-", "no law.json"
    if os.path.exists(best_law):
        chosen = json.load(open(best_law))
        best_law_model = chosen.get("model", "-")
        best_law_rule = chosen.get("fit", {}).get("selected_by", "-")
    figures = []
    r, z = dem["r"], dem["z"]
    d = dem["attrs"]["d_mean"]
    H, Rs = dem["attrs"]["H"], dem["attrs"]["R_s"]
    zmask = z <= H

    def save(fig, name, caption):
        fig.tight_layout()
        fig.savefig(os.path.join(out, name), dpi=90)
        plt.close(fig)
        figures.append((name, caption))

    def table(rows, head):
        s = "<table><tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in head) + "</tr>"
        for row in rows:
            s += "<tr>" + "".join(f"<td>{html.escape(str(x))}</td>" for x in row) + "</tr>"
        return s + "</table>"

    def fmt(x, digits=4):
        return f"{x:.{digits}g}" if isinstance(x, (int, float)) else ("-" if x is None else str(x))

    # 1. omega/Omega maps.
    n = 1 + len(preds)
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.2), squeeze=False)
    panels = [("DEM", dem)] + list(preds.items())
    for ax, (name, f) in zip(axes[0], panels):
        w = np.ma.masked_invalid(f["fields"]["omega_over_Omega"][zmask])
        m = ax.pcolormesh(1e3 * r, 1e3 * z[zmask], w, vmin=0, vmax=1, shading="nearest", cmap="viridis")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("r [mm]")
        ax.axvline(1e3 * Rs, color="w", lw=0.6, ls=":")
    axes[0][0].set_ylabel("z [mm]")
    fig.colorbar(m, ax=axes[0].tolist(), shrink=0.8, label="omega/Omega")
    save(fig, "omega_maps.png", "omega/Omega in the (r, z) plane: DEM (left) and each calibrated model. "
         "Dotted: the split radius R_s.")

    # 2. Profiles at several heights with the erf fits.
    heights = [k for k in range(len(z)) if z[k] <= H][:: max(1, int(np.sum(zmask)) // 4)][:4]
    fig, axes = plt.subplots(1, len(heights), figsize=(3.3 * len(heights), 3.0), squeeze=False)
    for ax, k in zip(axes[0], heights):
        y = dem["fields"]["omega_over_Omega"][k]
        e = dem["fields"].get("omega_over_Omega_stderr", np.zeros_like(dem["fields"]["omega_over_Omega"]))[k]
        ax.errorbar(1e3 * r, y, yerr=e, fmt="o", ms=3, color="k", label="DEM")
        rc, w = dem["band"]["R_c"][k], dem["band"]["W"][k]
        rr = np.linspace(r[0], r[-1], 200)
        if np.isfinite(rc):
            ax.plot(1e3 * rr, erf_profile(rr, rc, w), "k--", lw=0.8, label="erf fit (DEM)")
        for name, f in preds.items():
            ax.plot(1e3 * r, f["fields"]["omega_over_Omega"][k], "-", lw=1, label=name)
        ax.set_title(f"z = {1e3*z[k]:.1f} mm", fontsize=9)
        ax.set_xlabel("r [mm]")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel("omega/Omega")
    axes[0][-1].legend(fontsize=6)
    save(fig, "profiles.png", "omega/Omega against r at four heights: DEM with block standard errors and its erf fit, "
         "and each model.")

    # 3. R_c(z) and W(z).
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(8, 3.4))
    b = dem["band"]
    a1.errorbar(1e3 * b["R_c"], 1e3 * b["z"], xerr=1e3 * b["R_c_stderr"], fmt="o", color="k", ms=3, label="DEM")
    a2.errorbar(1e3 * b["W"], 1e3 * b["z"], xerr=1e3 * b["W_stderr"], fmt="o", color="k", ms=3, label="DEM")
    for name, f in preds.items():
        if f["band"]:
            a1.plot(1e3 * f["band"]["R_c"], 1e3 * f["band"]["z"], "-", label=name)
            a2.plot(1e3 * f["band"]["W"], 1e3 * f["band"]["z"], "-", label=name)
    fvh = summary.get("fenistein_van_hecke_R_c_surface")
    if fvh:
        a1.plot([1e3 * fvh], [1e3 * H], "r*", ms=10, label="Fenistein & van Hecke (surface)")
    for a, lab in ((a1, "R_c [mm]"), (a2, "W [mm]")):
        a.set_xlabel(lab)
        a.set_ylabel("z [mm]")
        a.set_ylim(0, 1e3 * H * 1.05)
    a1.legend(fontsize=6)
    save(fig, "band.png", "Band centre R_c(z) and width W(z): DEM (erf fit per height, 1-sigma), each model, and "
         "(R_s - R_c)/R_s = (H/R_s)^(5/2) at the surface.")

    # 4. Calibration: mu and anisotropy against the strain rate, with the fitted laws at
    # three pressures (the quartiles of the bins), and the yield surface against p.
    def yield_value(q, p):
        form, m = q.get("mu_max_form", "constant"), q.get("mu_max", np.nan)
        if form == "linear":
            return m + q.get("mu_max_slope", 0.0) * p
        if form == "exponential":
            return m + q.get("mu_max_delta", 0.0) * np.exp(-p / q.get("p_0", np.inf))
        return m + 0 * p

    def law_mu(name, q, g, p):
        if name == "stretched_exponential" and "gamma_dot_0" in q:
            return yield_value(q, p) * (1 - np.exp(-(g / q["gamma_dot_0"]) ** q["alpha"]))
        if name == "power_law" and "mu_ref" in q:
            return q["mu_ref"] * (g / q["gamma_dot_ref"]) ** q["n"]
        if name == "mu_of_I" and "mu_s" in q:
            I = g * q.get("d", d) / np.sqrt(p / q.get("rho_p", dem["attrs"]["rho_p"]))
            return q["mu_s"] + (q["mu_2"] - q["mu_s"]) / (1 + q["I_0"] / I)
        if name == "rate_independent" and "mu_max" in q:
            return yield_value(q, p) + 0 * g
        if name == "nonlocal_fluidity" and "mu_s" in q:  # its local limit mu_s + b I
            I = g * q.get("d", d) / np.sqrt(p / q.get("rho_p", dem["attrs"]["rho_p"]))
            return q["mu_s"] + q["b"] * I
        return None

    F = dem["fields"]
    if "mu" in F and "strain_rate" in F:
        fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(11, 3.4))
        ok = np.isfinite(F["mu"]) & np.isfinite(F["strain_rate"]) & (F["strain_rate"] > 0) & (F["pressure"] > 0)
        p_ok = F["pressure"][ok]
        norm = plt.Normalize(np.nanmin(p_ok), np.nanmax(p_ok))
        sc = a1.scatter(F["strain_rate"][ok], F["mu"][ok], c=p_ok, s=6, cmap="plasma", norm=norm)
        a2.scatter(F["strain_rate"][ok], F["anisotropy"][ok], c=p_ok, s=6, cmap="plasma", norm=norm)
        a3.scatter(p_ok, F["mu"][ok], c="grey", s=5, label="mu, DEM bins")
        a3.scatter(p_ok, F["anisotropy"][ok], c="C0", s=5, marker="x", label="anisotropy, DEM bins")
        fig.colorbar(sc, ax=a2, label="p [Pa]")
        g = np.logspace(np.log10(max(1e-4, np.nanmin(F["strain_rate"][ok]))), np.log10(np.nanmax(F["strain_rate"][ok])), 100)
        quartiles = [float(np.percentile(p_ok, q)) for q in (25, 50, 75)]
        styles = {"stretched_exponential": "-", "power_law": "--", "mu_of_I": "-.", "rate_independent": ":",
                  "nonlocal_fluidity": (0, (1, 1, 3, 1))}
        pp = np.linspace(np.nanmin(p_ok), np.nanmax(p_ok), 100)
        for name, law in laws.items():
            q = law.get("parameters", {})
            for k, p_q in enumerate(quartiles):
                mu = law_mu(name, q, g, p_q)
                if mu is not None:
                    a1.plot(g, mu, linestyle=styles.get(name, "-"), color=plt.cm.plasma(norm(p_q)), lw=1,
                            label=name if k == 1 else None)
            if name == "rate_independent" and "mu_max" in q:
                a3.plot(pp, yield_value(q, pp), "k:", label=f"rate_independent mu_max(p) ({q.get('mu_max_form', 'constant')})")
        claims = laws.get(next(iter(laws), ""), {}).get("claims", {}) if laws else {}
        ys = claims.get("1_yield_surface", {})
        if ys.get("parameters"):
            q = dict(ys["parameters"])
            q.setdefault("mu_max_form", ys.get("chosen", "constant"))
            a3.plot(pp, yield_value(q, pp), "C0-", label=f"a_max(p), upper envelope ({q['mu_max_form']})")
        mm = claims.get("2_anisotropy_below_mu_macro", {}).get("mu_macro_parameters")
        if mm:
            q = dict(mm)
            a3.plot(pp, yield_value(q, pp), "k-", lw=0.8, label="mu_macro(p), upper envelope of mu")
        for a, lab in ((a1, "mu = |tau|/p"), (a2, "anisotropy sigma_D/p")):
            a.set_xscale("log")
            a.set_xlabel("strain rate [1/s]")
            a.set_ylabel(lab)
        a3.set_xlabel("p [Pa]")
        a3.set_ylabel("mu, anisotropy")
        a1.legend(fontsize=6)
        a3.legend(fontsize=5)
        save(fig, "calibration.png", "The DEM bins (colour: pressure): mu and the anisotropy against the strain rate, "
             "with each calibrated steady law at the quartile pressures " +
             ", ".join(f"{x:.0f}" for x in quartiles) + " Pa (line colour: that pressure); right: the yield surface "
             "against p (upper envelopes of the anisotropy and of mu, and the rate-independent mu_max(p)).")

    # 5. DEM cost against the statistical error of the band. The windows after the
    # averaging start are split into non-overlapping groups of m consecutive windows; the
    # scatter (sample standard deviation) of the band fitted to each group is the
    # statistical error of an averaging time m x window. Every system (this scene and
    # the size-study runs, other sector angles of the same physics) gives one curve.
    run_info = summary.get("dem", {}).get("run", {})
    scene_info = summary.get("scene", {})

    def cost_curve(fields, info):
        W = fields["windows"]
        if "omega_over_Omega" not in W or "time" not in W:
            return []
        t_start = fields["attrs"].get("averaging_start_time", 0.0)
        use = np.where(W["time"] >= t_start)[0]
        zz, rr = fields["z"], fields["r"]
        k_top = max(k for k in range(len(zz)) if zz[k] <= H - 2 * d)
        n_mobile = max(1, info.get("mobile_particles", 1))
        seconds_per_step = n_mobile / info.get("particle_steps_per_second", np.nan)
        dt = info.get("time_step", np.nan)
        window = fields["attrs"].get("window_interval", np.nan)
        rows = []
        for m in range(1, len(use) // 2 + 1):
            groups = len(use) // m
            if groups < 2 or (rows and groups == rows[-1]["groups"]):
                continue
            rc, w = [], []
            for g in range(groups):
                sub = W["omega_over_Omega"][use[g * m:(g + 1) * m], k_top, :]
                with np.errstate(all="ignore"):
                    a, b = fit_band(rr, np.nanmean(sub, axis=0))
                if np.isfinite(a):
                    rc.append(a)
                    w.append(b)
            if len(rc) < 2:
                continue
            sim = m * window
            rows.append({"m": m, "groups": groups, "fitted": len(rc), "simulated_s": sim,
                         "wall_s": sim / dt * seconds_per_step, "particles": n_mobile,
                         "sigma_R_c_d": float(np.std(rc, ddof=1)) / d, "sigma_W_d": float(np.std(w, ddof=1)) / d})
        return rows

    systems = [(f"{scene_info.get('name', 'this scene')} ({run_info.get('mobile_particles', '?')} particles)",
                cost_curve(dem, run_info))]
    size_dir = os.path.join(run, "size")
    if os.path.isdir(size_dir):
        for name in sorted(os.listdir(size_dir)):
            f, sj = os.path.join(size_dir, name, "fields.h5"), os.path.join(size_dir, name, "dem_summary.json")
            if os.path.exists(f) and os.path.exists(sj):
                info = json.load(open(sj))
                systems.append((f"{name} ({info.get('mobile_particles', '?')} particles)", cost_curve(read_fields(f), info)))
    cost_rows = [(label, row) for label, rows in systems for row in rows]
    if cost_rows:
        fig, ax = plt.subplots(figsize=(4.8, 3.4))
        for k, (label, rows) in enumerate(systems):
            if not rows:
                continue
            x = [row["wall_s"] for row in rows]
            ax.loglog(x, [max(row["sigma_R_c_d"], 1e-3) for row in rows], "o-", color=f"C{k}", label=f"R_c, {label}")
            ax.loglog(x, [max(row["sigma_W_d"], 1e-3) for row in rows], "s--", color=f"C{k}", label=f"W, {label}")
        x0 = systems[0][1][0]["wall_s"] if systems[0][1] else None
        if x0:
            xs = np.array([x0, max(row["wall_s"] for _, row in cost_rows)])
            ax.loglog(xs, systems[0][1][0]["sigma_R_c_d"] * np.sqrt(x0 / xs), ":", color="grey", lw=0.8,
                      label="1/sqrt(cost)")
        ax.set_xlabel("DEM wall time of the averaging [s]")
        ax.set_ylabel("statistical error of the band [d]")
        ax.set_title(f"near the surface (z <= H - 2 d)", fontsize=9)
        ax.legend(fontsize=6)
        save(fig, "dem_cost.png", "DEM cost against the statistical error of the band near the surface: the "
             "standard deviation of the band fitted to non-overlapping groups of m time windows, against the DEM "
             "wall time of m windows; one curve per system size (output/size study sectors).")

    # 6. Continuum cost against discretisation error.
    conv = summary.get("continuum_convergence", {})
    conv_rows = [row for row in conv.get("rows", []) if row.get("status") == 0 and "R_c_error_percent" in row]
    if conv_rows:
        fig, ax = plt.subplots(figsize=(4.8, 3.4))
        for degree, marker in ((1, "o"), (2, "s")):
            rows = [row for row in conv_rows if row["degree"] == degree and row.get("n_dofs", 0) < max(x["n_dofs"] for x in conv_rows)]
            if not rows:
                continue
            t = [row["solve_seconds"] for row in rows]
            ax.loglog(t, [max(row["R_c_error_percent"], 1e-4) for row in rows], marker + "-", label=f"Q{degree}: R_c")
            ax.loglog(t, [max(row["W_error_percent"], 1e-4) for row in rows], marker + "--", label=f"Q{degree}: W")
        ax.axhline(1.0, color="grey", lw=0.6, ls=":")
        ax.set_xlabel("continuum solve time [s]")
        ax.set_ylabel("error against the finest mesh [%]")
        ax.legend(fontsize=7)
        save(fig, "continuum_cost.png", f"Continuum cost against discretisation error ({conv.get('model')}): the surface "
             "band of each mesh against the finest (Q2, most refinements); dotted: 1 %.")

    # 7. Calibrate here, predict there (other fill heights, rotation rates).
    transfer = summary.get("transfer", {})
    transfer_rows = []
    if transfer:
        fig, ax = plt.subplots(figsize=(4.8, 3.6))
        for k, (name, t) in enumerate(sorted(transfer.items())):
            tb = t.get("dem_band", {})
            zz = np.array([np.nan if v is None else v for v in tb.get("z", [])], dtype=float)
            rc = np.array([np.nan if v is None else v for v in tb.get("R_c", [])], dtype=float)
            colour = f"C{k}"  # one colour per scene, one line style per model
            ax.plot(1e3 * rc, 1e3 * zz, "o", ms=3, color=colour, label=f"DEM {name}")
            tdir = os.path.join(run, "transfer", name)
            for style, m in zip(("-", "--", ":", "-."), t.get("models", {})):
                pf = os.path.join(tdir, "predictions", m, "prediction.h5")
                if os.path.exists(pf):
                    pb = read_fields(pf)["band"]
                    ax.plot(1e3 * pb["R_c"], 1e3 * pb["z"], style, lw=0.8, color=colour, label=f"{m} {name}")
            for m, e in t.get("models", {}).items():
                sfc = e.get("surface", {})
                transfer_rows.append([name, fmt(1e3 * t["H"], 3), fmt(t["Omega"], 3), m,
                                      fmt(sfc.get("R_c_error_diameters"), 3), fmt(sfc.get("R_c_error_percent"), 3),
                                      fmt(sfc.get("W_error_diameters"), 3), fmt(sfc.get("W_error_percent"), 3),
                                      fmt(e.get("omega_over_Omega_error", {}).get("rms"), 3),
                                      fmt(t.get("dem_omega_over_Omega_rms_vs_this_scene"), 3)])
        ax.set_xlabel("R_c [mm]")
        ax.set_ylabel("z [mm]")
        ax.legend(fontsize=5)
        save(fig, "transfer.png", "Calibrated on this scene, predicted on the transfer scenes: DEM band centres "
             "(points) and each model's (lines).")

    # 8. The validation matrix as a figure: R_c(z) and W(z) on every scene, the DEM with its
    # standard errors (bars), each model's prediction (lines); the shaded heights are outside
    # 0.2 H <= z <= H - 2 d, where the matrix's rms is not taken.
    profile_scenes = [(summary["scene"]["name"] + " (calibration)", run)]
    profile_scenes += [(name, os.path.join(run, "transfer", name)) for name in sorted(summary.get("transfer", {}))]
    profile_scenes = [(n, sd) for n, sd in profile_scenes if os.path.exists(os.path.join(sd, "fields.h5"))]
    if profile_scenes:
        fig, axes = plt.subplots(len(profile_scenes), 2, figsize=(7.0, 2.6 * len(profile_scenes)), squeeze=False)
        for row, (name, sdir) in enumerate(profile_scenes):
            fd = read_fields(os.path.join(sdir, "fields.h5"))
            band, Hs, ds = fd["band"], fd["attrs"]["H"], fd["attrs"]["d_mean"]
            for col, (key, label) in enumerate((("R_c", "R_c [mm]"), ("W", "W [mm]"))):
                ax = axes[row][col]
                err = band.get(key + "_stderr", np.zeros_like(band[key]))
                ax.errorbar(1e3 * band[key], 1e3 * band["z"], xerr=1e3 * err, fmt="o", ms=3, color="k", lw=0.8,
                            label="DEM")
                for k, m in enumerate(sorted((summary.get("models") or {}))):
                    pf = os.path.join(sdir, "predictions", m, "prediction.h5")
                    if os.path.exists(pf):
                        pb = read_fields(pf)["band"]
                        ax.plot(1e3 * pb[key], 1e3 * pb["z"], "-", lw=0.9, color=f"C{k}", label=m)
                ax.axhspan(0, 1e3 * 0.2 * Hs, color="0.9", zorder=0)
                ax.axhspan(1e3 * (Hs - 2 * ds), 1e3 * Hs, color="0.9", zorder=0)
                ax.set_xlabel(label)
                ax.set_ylabel("z [mm]")
                ax.set_title(name, fontsize=8)
                if row == 0 and col == 1:
                    ax.legend(fontsize=6)
        save(fig, "validation_profiles.png", "The validation matrix: R_c(z) and W(z) of the DEM (points, bars: block "
             "standard errors) and of each model calibrated on this scene (lines), on this scene and on each transfer "
             "scene; grey: heights outside 0.2 H <= z <= H - 2 d.")

    # 9. The DEM band's history: the mean R_c and W over the validation heights of successive
    # chunks of time windows from the shear start; shaded: the averaging interval.
    history_scenes = [(summary["scene"]["name"] + " (calibration)", summary.get("dem", {}).get("steadiness", {}))]
    history_scenes += [(n, t.get("dem_steadiness", {})) for n, t in sorted(summary.get("transfer", {}).items())]
    history_scenes = [(n, st) for n, st in history_scenes if st.get("history", {}).get("R_c_mean")]
    if history_scenes:
        fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.8))
        for k, (name, st) in enumerate(history_scenes):
            h = st["history"]
            for col, key in enumerate(("R_c_mean", "W_mean")):
                axes[col].plot(h["time"], 1e3 * np.array(h[key]), "o-", ms=2.5, lw=0.8, color=f"C{k}", label=name)
        for col, label in enumerate(("mean R_c [mm]", "mean W [mm]")):
            axes[col].set_xlabel("time since the shear start [s]")
            axes[col].set_ylabel(label)
        axes[1].legend(fontsize=6)
        save(fig, "band_history.png", "The DEM band of successive chunks of time windows (chunk length in summary.json "
             "dem.steadiness.history), mean over the heights 0.2 H <= z <= H - 2 d that have a band in every chunk; "
             "the steadiness test compares the two halves of each scene's averaging interval.")

    # The page.
    model_rows = []
    for name, m in models.items():
        s = m.get("surface", {})
        e = m.get("omega_over_Omega_error", {})
        model_rows.append([name, fmt(s.get("R_c_model")), fmt(s.get("R_c_error_diameters"), 3),
                           fmt(s.get("R_c_error_percent"), 3), fmt(s.get("W_model")),
                           fmt(s.get("W_error_diameters"), 3), fmt(s.get("W_error_percent"), 3),
                           fmt(e.get("rms"), 3), fmt(m.get("solver", {}).get("newton_iterations")),
                           fmt(m.get("solver", {}).get("solve_seconds"), 3)])
    param_rows = []
    for name, law in laws.items():
        unc = law.get("uncertainty", {})
        for k, v in law.get("parameters", {}).items():
            u = unc.get(k, {})
            ci = u.get("ci95") if isinstance(u, dict) else None
            param_rows.append([name, k, fmt(v), fmt(ci[0]) + " .. " + fmt(ci[1]) if ci else "-"])
    claims = {}
    if os.path.exists(best_law):
        claims = json.load(open(best_law)).get("claims", {})
    claim_rows = [[k, json.dumps(v)[:160]] for k, v in claims.items()]
    stage_rows = [[k, v.get("status", ""), fmt(v.get("wall_seconds"), 3)] for k, v in summary.get("stages", {}).items()]
    # The validation matrix: every model on this scene and on each transfer scene, rms over
    # 0.2 H <= z <= H - 2 d (summary.json models.*.validation), beside the DEM's own errors.
    matrix_rows = []
    scenes = [(summary["scene"]["name"] + " (calibration)", (summary.get("models") or {}))]
    scenes += [(name, t.get("models", {})) for name, t in sorted(summary.get("transfer", {}).items())]
    for name, models in scenes:
        for m, e in models.items():
            v = e.get("validation", {})
            if not v.get("heights"):
                continue
            W = fmt(v.get("W_rms_percent"), 3)
            if v.get("W_mesh_converged") is False:  # a width set by the mesh is no error figure
                W = f"not converged in the mesh ({fmt(v.get('W_mesh_change_percent'), 2)} % per refinement)"
            matrix_rows.append([name, m, fmt(v.get("R_c_rms_diameters"), 3), W,
                                fmt(e.get("omega_over_Omega_error", {}).get("rms_interior"), 3), str(v.get("heights")),
                                fmt(v.get("dem_R_c_stderr_median_diameters"), 2),
                                fmt(v.get("dem_W_stderr_median_percent"), 2),
                                fmt(v.get("W_mesh_change_percent"), 2),
                                "yes" if v.get("meets_targets") else html.escape(v.get("misses_targets_by", "-"))])
    # Is each scene's DEM band steady over its averaging interval (summary dem.steadiness)?
    steady_rows = []
    steady_scenes = [(summary["scene"]["name"] + " (calibration)", summary.get("dem", {}).get("steadiness", {}))]
    steady_scenes += [(n, t.get("dem_steadiness", {})) for n, t in sorted(summary.get("transfer", {}).items())]
    for name, st in steady_scenes:
        if "heights" in st:
            pm = lambda v, e: f"{fmt(v, 2)} &plusmn; {fmt(e, 2)}"
            steady_rows.append([name, str(st.get("windows")),
                                pm(st.get("mean_R_c_drift_diameters"), st.get("mean_R_c_drift_stderr_diameters")),
                                pm(st.get("mean_W_drift_percent"), st.get("mean_W_drift_stderr_percent")),
                                fmt(st.get("mean_abs_z_R_c"), 2), fmt(st.get("mean_abs_z_W"), 2),
                                f"{st.get('heights_drifting_beyond_2_stderr')} of {st.get('heights')}",
                                "yes" if st.get("steady") else "no"])
        elif st:
            steady_rows.append([name, "-", "-", "-", "-", "-", html.escape(str(st.get("status", ""))), "unknown"])
    failed = [[k, v.get("message", "")] for k, v in summary.get("stages", {}).items()
              if v.get("status") not in ("done", "")]
    page = f"""<!DOCTYPE html><html><head><meta charset="utf-8"><title>shearband report: {html.escape(summary['scene']['name'])}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:1em auto}}table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #bbb;padding:2px 6px}}img{{max-width:100%}}</style></head><body>
<h1>shearband validation report</h1>
<p>Scene <b>{html.escape(summary['scene']['name'])}</b> ({html.escape(summary['scene']['geometry'])}, H = {1e3*H:.1f} mm,
R_s = {1e3*Rs:.1f} mm, d = {1e3*d:.2f} mm); {html.escape(summary['source']['program'])}; summary of
{html.escape(summary['source']['date'])}; report made {datetime.datetime.utcnow().strftime('%Y-%m-%d %H:%M UTC')} with Python
{platform.python_version()}, matplotlib {matplotlib.__version__}, h5py {h5py.__version__}.</p>
<h2>DEM</h2><p>{html.escape(json.dumps(run_info))}</p>
<h2>Validation matrix</h2><p>Calibrated on this scene only (law.json: <b>{html.escape(str(best_law_model))}</b>,
{html.escape(str(best_law_rule))}); the transfer scenes are only predicted. Band errors rms over 0.2 H &le; z &le; H - 2 d;
the DEM's median standard errors of the band beside them.</p>
{table(matrix_rows, ["scene", "model", "R_c rms [d]", "W rms [%]", "omega/Omega rms (2 d inside)", "heights", "DEM R_c stderr [d]", "DEM W stderr [%]", "W change, mesh refined once less [%]", "targets (0.5 d, 10 %)"]) if matrix_rows else "<p>no band to compare</p>"}
<h3>Is the DEM band steady?</h3><p>The erf band of the first and the second half of the time windows in the
averaging interval; drift = second - first (mean over 0.2 H &le; z &le; H - 2 d), |z| = |drift| / its standard error.</p>
{table(steady_rows, ["scene", "windows", "R_c drift [d]", "W drift [%]", "mean |z| R_c", "mean |z| W", "heights beyond 2 stderr", "steady"]) if steady_rows else "<p>no time windows in fields.h5</p>"}
<p>Steady: {html.escape(next((st.get("steady_rule", "") for _, st in steady_scenes if st.get("steady_rule")), ""))};
standard errors from a jackknife over blocks of averaging/block interval.</p>
<h2>Models against the DEM (at the highest common band height)</h2>
{table(model_rows, ["model", "R_c [m]", "dR_c [d]", "dR_c [%]", "W [m]", "dW [d]", "dW [%]", "omega/Omega rms", "Newton its", "solve [s]"])}
<p>Best model by the bin-wise omega/Omega error: <b>{html.escape(summary.get('best_model_by_omega_error', '-'))}</b>.</p>
{('<h3>Stages that did not produce a model</h3>' + table(failed, ['stage', 'message'])) if failed else ''}
"""
    for name, caption in figures:
        page += f'<figure><img src="{name}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}</figcaption></figure>\n'
    page += "<h2>Calibrated parameters (95 % intervals)</h2>" + table(param_rows, ["model", "parameter", "value", "95 % interval"])
    page += "<h2>The seed's claims (law.json)</h2>" + (table(claim_rows, ["claim", "measured"]) if claim_rows else "<p>none recorded</p>")
    if cost_rows:
        page += "<h2>DEM cost against the statistical error of the band</h2>" + table(
            [[html.escape(label), row["particles"], fmt(row["simulated_s"], 3), fmt(row["wall_s"], 3),
              f"{row['fitted']} of {row['groups']}", fmt(row["sigma_R_c_d"], 3), fmt(row["sigma_W_d"], 3)]
             for label, row in cost_rows],
            ["system", "particles", "averaging time [s]", "DEM wall time [s]", "groups fitted", "sigma R_c [d]",
             "sigma W [d]"])
    if conv_rows:
        page += "<h2>Continuum cost against discretisation error</h2>" + table(
            [[row["degree"], row["refinements"], fmt(row.get("n_dofs")), fmt(row.get("solve_seconds"), 3),
              fmt(row.get("R_c_error_percent"), 3), fmt(row.get("W_error_percent"), 3),
              fmt(row.get("omega_over_Omega_rms_error"), 3)] for row in conv.get("rows", []) if row.get("status") == 0],
            ["degree", "refinements", "dofs", "solve [s]", "R_c error [%]", "W error [%]", "omega/Omega rms"])
    if transfer_rows:
        page += ("<h2>Calibrate here, predict there</h2><p>Errors of the predictions with this scene's laws on "
                 "the transfer scenes (at their highest common band height); the last column: the rms difference "
                 "of the transfer scene's DEM omega/Omega from this scene's (same grid only: the rotation-rate "
                 "collapse).</p>" + table(transfer_rows, ["scene", "H [mm]", "Omega [1/s]", "model", "dR_c [d]",
                                                          "dR_c [%]", "dW [d]", "dW [%]", "omega/Omega rms",
                                                          "DEM rms vs this scene"]))
    else:
        page += ("<h2>Calibrate here, predict there</h2><p>No transfer scenes in this run "
                 "(shearband run SCENE.prm --transfer OTHER.prm,...).</p>")
    page += "<h2>Stages</h2>" + table(stage_rows, ["stage", "status", "wall time [s]"])
    # The publications of the band measure and of the models in this report.
    refs = summary.get("references", {})
    cited = list(refs.get("band", []))
    for m in sorted(models):
        cited += [r for r in refs.get("models", {}).get(m, []) if r not in cited]
    if cited:
        page += "<h2>References</h2><ul>" + "".join(f"<li>{html.escape(r)}</li>" for r in cited) + "</ul>"
    page += "</body></html>\n"
    tmp = os.path.join(out, "index.html.tmp")
    with open(tmp, "w") as fh:
        fh.write(page)
    os.replace(tmp, os.path.join(out, "index.html"))


if __name__ == "__main__":
    main()
