#!/usr/bin/python3
"""The validation report of a shearband run directory (issue #6).

  /usr/bin/python3 compare/report.py DIR   (shearband report DIR writes it to DIR/report/ and runs it)

Reads the run through shearband_io.py (scripts/; beside it in DIR/report/): DIR/summary.json (shearband compare),
DIR/fields.h5 (the DEM fields and their band), the predictions of the models summary.json
names (DIR/predictions/MODEL/prediction.h5), DIR/law.json, DIR/laws/*.json and the
transfer scenes (DIR/transfer/NAME). Writes DIR/report/index.html with every figure beside
it as PNG (200 dpi, shown) and SVG (linked): a self-contained folder.

Every band in the report is the C++ erf fit (the /band datasets of fields.h5 and
prediction.h5, and summary.json); the report fits nothing itself. The DEM cost figure
plots summary.json dem.cost_curves (shearband compare). A figure whose data is not in the
run is replaced by a sentence saying what is missing.

Figures: omega/Omega maps (DEM and models), DEM pressure and volume-fraction maps,
omega/Omega profiles, R_c(z) and W(z), mu and the anisotropy against the strain rate with
the calibrated laws, mu against the inertial number, the anisotropy transient with the
evolution law, DEM cost, continuum cost, transfer scenes, the validation matrix's
profiles, the band's history. Tables: the DEM run, the validation matrix, steadiness,
models, calibrated parameters, the seed's claims (law.json), DEM and continuum cost,
transfer errors, stages, references.

Needs Debian's python3-matplotlib, -h5py, -numpy.
"""
import datetime
import functools
import html
import os
import platform
import re
import sys
from math import erf

import h5py
import matplotlib
import numpy as np

try:
    import shearband_io
except ImportError:  # run from the source tree: the loader is in scripts/
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts"))
    import shearband_io

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PNG_DPI = 200


class Raw(str):
    """A table cell that is already HTML (not escaped again)."""


def to_html(x):
    return x if isinstance(x, Raw) else html.escape(str(x))


def fmt(x, digits=4):
    """A number for people: `digits` significant digits, integers in full, powers of ten as 10^n."""
    if x is None:
        return "-"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return f"{int(x):,}"
    if isinstance(x, (float, np.floating)):
        if not np.isfinite(x):
            return "-"
        s = f"{x:.{digits}g}"
        if "e" in s:
            mantissa, exponent = s.split("e")
            return Raw(f"{mantissa} &times; 10<sup>{int(exponent)}</sup>")
        return s
    if isinstance(x, list):
        return Raw(", ".join(to_html(fmt(v, digits)) for v in x))
    return str(x)


def text_number(x, digits=4):
    """A number in a caption (plain text)."""
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def interval(ci, digits=4):
    """A 95 % interval [lo, hi] as text ("-" without one)."""
    if not isinstance(ci, (list, tuple)) or len(ci) != 2 or ci == [None, None]:
        return "-"
    return Raw(f"{to_html(fmt(ci[0], digits))} .. {to_html(fmt(ci[1], digits))}")


def table(rows, head):
    s = "<table><tr>" + "".join(f"<th>{to_html(h)}</th>" for h in head) + "</tr>"
    for row in rows:
        s += "<tr>" + "".join(f"<td>{to_html(x)}</td>" for x in row) + "</tr>"
    return s + "</table>"


def erf_profile(r, rc, w):
    """The C++ band fit's erf profile from its R_c and W (drawn, not refitted)."""
    return np.array([0.5 + 0.5 * erf((x - rc) / w) for x in r])


# Every figure the report can write; one not written this time is removed, not left stale.
FIGURES = ("omega_maps", "dem_maps", "profiles", "band", "calibration", "mu_inertial", "evolution", "sigma_rz", "dem_cost",
           "continuum_cost", "transfer", "validation_profiles", "band_history")


class Page:
    """The report's figures (PNG + SVG) and, where data is missing, the sentence saying so."""

    def __init__(self, out):
        self.out = out
        self.items = []

    def remove_stale(self):
        written = {a for kind, a, _ in self.items if kind == "figure"}
        for stem in set(FIGURES) - written:
            for ext in (".png", ".svg"):
                path = os.path.join(self.out, stem + ext)
                if os.path.exists(path):
                    os.remove(path)

    def figure(self, fig, name, caption):
        stem = os.path.splitext(name)[0]
        fig.savefig(os.path.join(self.out, stem + ".png"), dpi=PNG_DPI)
        fig.savefig(os.path.join(self.out, stem + ".svg"))
        plt.close(fig)
        self.items.append(("figure", stem, caption))

    def missing(self, title, why):
        self.items.append(("missing", title, why))

    def html(self):
        s = ""
        for kind, a, b in self.items:
            if kind == "figure":
                s += (f'<figure><a href="{a}.svg"><img src="{a}.png" alt="{html.escape(b)}"></a>'
                      f'<figcaption>{html.escape(b)} (<a href="{a}.svg">SVG</a>)</figcaption></figure>\n')
            else:
                s += f'<p class="missing"><b>{html.escape(a)}:</b> {html.escape(b)}</p>\n'
        return s


def subplots(nrows, ncols, size):
    return plt.subplots(nrows, ncols, figsize=size, squeeze=False, layout="constrained")


# ---------------------------------------------------------------------------------------------
# Maps and band figures.

def rz_map(ax, dem, values, label, cmap, vmin=None, vmax=None):
    """One field in the (r, z) plane below the fill height, with the split radius dotted."""
    A = dem.attrs
    zmask = dem.z <= A["H"]
    m = ax.pcolormesh(1e3 * dem.r, 1e3 * dem.z[zmask], np.ma.masked_invalid(values[zmask]), vmin=vmin, vmax=vmax,
                      shading="nearest", cmap=cmap)
    ax.axvline(1e3 * A["R_s"], color="w", lw=0.6, ls=":")
    ax.set_xlabel("r [mm]")
    ax.set_title(label, fontsize=9)
    return m


def fig_omega_maps(page, dem, preds):
    panels = [("DEM", dem)] + list(preds.items())
    ncols = min(3, len(panels))  # rows of three panels stay legible on a page
    nrows = -(-len(panels) // ncols)
    fig, axes = subplots(nrows, ncols, (3.6 * ncols, 3.0 * nrows))
    for k, ax in enumerate(axes.flat):
        if k >= len(panels):
            ax.set_visible(False)
            continue
        name, f = panels[k]
        m = rz_map(ax, f, f.fields["omega_over_Omega"], name, "viridis", 0, 1)
        if k % ncols == 0:
            ax.set_ylabel("z [mm]")
    fig.colorbar(m, ax=axes.ravel().tolist(), shrink=0.8, label="omega/Omega [1]")
    page.figure(fig, "omega_maps.png", "omega/Omega in the (r, z) plane: DEM (left) and each calibrated model. "
                "Dotted: the split radius R_s.")


def fig_dem_maps(page, dem):
    F = dem.fields
    have = [(k, lab, cmap) for k, lab, cmap in (("pressure", "pressure p", "magma"),
                                                ("volume_fraction", "volume fraction", "cividis")) if k in F]
    if not have:
        page.missing("DEM pressure and volume-fraction maps", "fields.h5 has neither /fields/pressure nor "
                     "/fields/volume_fraction")
        return
    fig, axes = subplots(1, len(have), (4.4 * len(have), 3.2))
    for ax, (k, lab, cmap) in zip(axes[0], have):
        m = rz_map(ax, dem, F[k], f"DEM {lab}", cmap)
        fig.colorbar(m, ax=ax, shrink=0.9, label=f"{lab} [{dem.units[k]}]")
    axes[0][0].set_ylabel("z [mm]")
    absent = [k for k in ("pressure", "volume_fraction") if k not in F]
    page.figure(fig, "dem_maps.png", "The DEM's " + " and ".join(lab for _, lab, _ in have) +
                " in the (r, z) plane (bin averages over the averaging interval), below the fill height. Dotted: R_s." +
                (f" Not in fields.h5: {', '.join(absent)}." if absent else ""))


def fig_profiles(page, dem, preds):
    if not dem.band:
        page.missing("omega/Omega profiles", "fields.h5 has no /band")
        return
    z, r, H = dem.z, dem.r, dem.attrs["H"]
    inside = [k for k in range(len(z)) if z[k] <= H]
    heights = inside[:: max(1, len(inside) // 4)][:4]
    fig, axes = subplots(1, len(heights), (3.3 * len(heights), 3.0))
    w = dem.fields["omega_over_Omega"]
    err = dem.fields.get("omega_over_Omega_stderr", np.zeros_like(w))
    rr = np.linspace(r[0], r[-1], 200)
    for ax, k in zip(axes[0], heights):
        ax.errorbar(1e3 * r, w[k], yerr=err[k], fmt="o", ms=3, color="k", label="DEM")
        rc, width = dem.band["R_c"][k], dem.band["W"][k]
        if np.isfinite(rc):
            ax.plot(1e3 * rr, erf_profile(rr, rc, width), "k--", lw=0.8, label="erf fit (DEM, C++)")
        for name, f in preds.items():
            ax.plot(1e3 * r, f.fields["omega_over_Omega"][k], "-", lw=1, label=name)
        ax.set_title(f"z = {1e3 * z[k]:.1f} mm", fontsize=9)
        ax.set_xlabel("r [mm]")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel("omega/Omega [1]")
    axes[0][-1].legend(fontsize=6)
    page.figure(fig, "profiles.png", "omega/Omega against r at four heights: DEM with block standard errors and "
                "its erf band (the /band fit of fields.h5), and each model.")


def fig_band(page, dem, preds, summary):
    b = dem.band
    if not b:
        page.missing("Band centre and width", "fields.h5 has no /band")
        return
    H = dem.attrs["H"]
    fig, axes = subplots(1, 2, (8, 3.4))
    a1, a2 = axes[0]
    zero = np.zeros_like(b["z"])
    a1.errorbar(1e3 * b["R_c"], 1e3 * b["z"], xerr=1e3 * b.get("R_c_stderr", zero), fmt="o", color="k", ms=3,
                label="DEM")
    a2.errorbar(1e3 * b["W"], 1e3 * b["z"], xerr=1e3 * b.get("W_stderr", zero), fmt="o", color="k", ms=3, label="DEM")
    for name, f in preds.items():
        if f.band:
            a1.plot(1e3 * f.band["R_c"], 1e3 * f.band["z"], "-", label=name)
            a2.plot(1e3 * f.band["W"], 1e3 * f.band["z"], "-", label=name)
    fvh = summary.get("fenistein_van_hecke_R_c_surface")
    if fvh:
        a1.plot([1e3 * fvh], [1e3 * H], "r*", ms=10, label="Fenistein & van Hecke (surface)")
    for a, lab in ((a1, "R_c [mm]"), (a2, "W [mm]")):
        a.set_xlabel(lab)
        a.set_ylabel("z [mm]")
        a.set_ylim(0, 1e3 * H * 1.05)
    a1.legend(fontsize=6)
    page.figure(fig, "band.png", "Band centre R_c(z) and width W(z): DEM (the erf fit per height of fields.h5's "
                "/band, 1-sigma), each model (prediction.h5's /band), and (R_s - R_c)/R_s = (H/R_s)^(5/2) at the "
                "surface.")


# ---------------------------------------------------------------------------------------------
# Calibration figures: the DEM bins against the calibrated laws.

LAW_STYLES = {"stretched_exponential": "-", "power_law": "--", "mu_of_I": "-.", "rate_independent": ":",
              "nonlocal_fluidity": (0, (1, 1, 3, 1))}


def yield_value(q, p):
    """mu_max(p) of a law or an envelope; without mu_max_form the form is the one its parameters belong to."""
    implied = "exponential" if "p_0" in q else "linear" if "mu_max_slope" in q else "constant"
    form, m = q.get("mu_max_form") or implied, q.get("mu_max", np.nan)
    if form == "linear":
        return m + q.get("mu_max_slope", 0.0) * p
    if form == "exponential":
        return m + q.get("mu_max_delta", 0.0) * np.exp(-p / q.get("p_0", np.inf))
    return m + 0 * p


def law_mu(name, q, g, p, d, rho_p):
    """mu of a calibrated steady law at strain rate g [1/s] and pressure p [Pa], or None."""
    inertial = g * q.get("d", d) / np.sqrt(p / q.get("rho_p", rho_p))
    if name == "stretched_exponential" and "gamma_dot_0" in q:
        return yield_value(q, p) * (1 - np.exp(-(g / q["gamma_dot_0"]) ** q["alpha"]))
    if name == "power_law" and "mu_ref" in q:
        return q["mu_ref"] * (g / q["gamma_dot_ref"]) ** q["n"]
    if name == "mu_of_I" and "mu_s" in q:
        return q["mu_s"] + (q["mu_2"] - q["mu_s"]) / (1 + q["I_0"] / inertial)
    if name == "rate_independent" and "mu_max" in q:
        return yield_value(q, p) + 0 * g
    if name == "nonlocal_fluidity" and "mu_s" in q:  # its local limit mu_s + b I
        return q["mu_s"] + q["b"] * inertial
    return None


def data_limits(v, log=False, margin=0.06):
    """Axis limits that hold every data point, with a margin (a factor 2 on a log axis)."""
    lo, hi = float(np.nanmin(v)), float(np.nanmax(v))
    if log:
        return lo / 2, hi * 2
    span = (hi - lo) or abs(hi) or 1.0
    return lo - margin * span, hi + margin * span


class Bins:
    """The DEM bins with a rate, a pressure and mu (the calibration's raw data)."""

    def __init__(self, dem):
        F = dem.fields
        self.ok = np.isfinite(F["mu"]) & np.isfinite(F["strain_rate"]) & (F["strain_rate"] > 0) & (F["pressure"] > 0)
        self.rate, self.mu, self.p = F["strain_rate"][self.ok], F["mu"][self.ok], F["pressure"][self.ok]
        self.anisotropy = F["anisotropy"][self.ok]
        if self.p.size:
            self.quartiles = [float(np.percentile(self.p, q)) for q in (25, 50, 75)]
            self.norm = plt.Normalize(self.p.min(), self.p.max())


def draw_laws(ax, laws, bins, x, rate_of_x, d, rho_p, ylim):
    """Each law at the quartile pressures (clipped to the view); the names of laws outside it."""
    outside = []
    for name, law in laws.items():
        drawn, seen = False, False
        for k, p_q in enumerate(bins.quartiles):
            mu = law_mu(name, law.parameters, rate_of_x(x, p_q), p_q, d, rho_p)
            if mu is None:
                continue
            drawn, seen = True, seen or bool(np.any((mu >= ylim[0]) & (mu <= ylim[1])))
            ax.plot(x, mu, linestyle=LAW_STYLES.get(name, "-"), color=plt.cm.plasma(bins.norm(p_q)), lw=1,
                    label=name if k == 1 else None)
        if drawn and not seen:
            outside.append(name)
    ax.set_ylim(*ylim)
    return outside


def outside_note(outside):
    return f" Outside the view (not visible): {', '.join(outside)}." if outside else ""


def fig_calibration(page, dem, laws, chosen_claims):
    F = dem.fields
    if not all(k in F for k in ("mu", "strain_rate", "pressure", "anisotropy")):
        page.missing("Calibration figure", "fields.h5 lacks one of /fields/mu, strain_rate, pressure, anisotropy")
        return None
    bins = Bins(dem)
    if bins.mu.size < 2:
        page.missing("Calibration figure", "fewer than two DEM bins with mu, a strain rate > 0 and p > 0")
        return None
    d, rho_p = dem.attrs["d_mean"], dem.attrs["rho_p"]
    fig, axes = subplots(1, 3, (11, 3.4))
    a1, a2, a3 = axes[0]
    sc = a1.scatter(bins.rate, bins.mu, c=bins.p, s=6, cmap="plasma", norm=bins.norm)
    a2.scatter(bins.rate, bins.anisotropy, c=bins.p, s=6, cmap="plasma", norm=bins.norm)
    fig.colorbar(sc, ax=a2, label="p [Pa]")
    xlim = data_limits(bins.rate, log=True)
    g = np.logspace(np.log10(xlim[0]), np.log10(xlim[1]), 200)
    outside = draw_laws(a1, laws, bins, g, lambda x, p: x, d, rho_p, data_limits(bins.mu))
    a2.set_ylim(*data_limits(bins.anisotropy))
    for a, lab in ((a1, "mu = |tau|/p [1]"), (a2, "anisotropy sigma_D/p [1]")):
        a.set_xscale("log")
        a.set_xlim(*xlim)
        a.set_xlabel("strain rate [1/s]")
        a.set_ylabel(lab)
    a1.legend(fontsize=6)
    yield_panel(a3, bins, laws, chosen_claims)
    page.figure(fig, "calibration.png", "The DEM bins (colour: pressure): mu and the anisotropy against the strain "
                "rate, with each calibrated steady law at the quartile pressures " +
                ", ".join(f"{x:.0f}" for x in bins.quartiles) + " Pa (line colour: that pressure); the axes hold "
                "the DEM data, the laws are clipped to them." + outside_note(outside) + " Right: the yield surface "
                "against p (upper envelopes of the anisotropy and of mu, and the rate-independent mu_max(p)).")
    return bins


def yield_panel(ax, bins, laws, claims):
    pp = np.linspace(bins.p.min(), bins.p.max(), 100)
    ax.scatter(bins.p, bins.mu, c="grey", s=5, label="mu, DEM bins")
    ax.scatter(bins.p, bins.anisotropy, c="C0", s=5, marker="x", label="anisotropy, DEM bins")
    q = laws["rate_independent"].parameters if "rate_independent" in laws else {}
    if "mu_max" in q:
        ax.plot(pp, yield_value(q, pp), "k:", label=f"rate_independent mu_max(p) ({q.get('mu_max_form', 'constant')})")
    ys = claims.get("1_yield_surface", {})
    if ys.get("parameters"):
        q = dict(ys["parameters"])
        q.setdefault("mu_max_form", ys.get("chosen"))
        ax.plot(pp, yield_value(q, pp), "C0-", label=f"a_max(p), upper envelope ({ys.get('chosen', '-')})")
    mm = claims.get("2_anisotropy_below_mu_macro", {}).get("mu_macro_parameters")
    if mm:
        ax.plot(pp, yield_value(dict(mm), pp), "k-", lw=0.8, label="mu_macro(p), upper envelope of mu")
    ax.set_xlabel("p [Pa]")
    ax.set_ylabel("mu, anisotropy [1]")
    ax.legend(fontsize=5)


def fig_inertial(page, dem, laws, bins):
    if bins is None:
        page.missing("mu against the inertial number", "fields.h5 lacks the stress or strain-rate fields")
        return
    d, rho_p = dem.attrs["d_mean"], dem.attrs["rho_p"]
    if "inertial_number" in dem.fields:
        inertial, source = dem.fields["inertial_number"][bins.ok], "fields.h5's /fields/inertial_number"
    else:
        inertial = bins.rate * d / np.sqrt(bins.p / rho_p)
        source = "strain_rate d_mean / sqrt(p / rho_p) from fields.h5 (it has no /fields/inertial_number)"
    fig, axes = subplots(1, 1, (5.6, 3.6))
    ax = axes[0][0]
    sc = ax.scatter(inertial, bins.mu, c=bins.p, s=6, cmap="plasma", norm=bins.norm)
    fig.colorbar(sc, ax=ax, label="p [Pa]")
    ok = inertial > 0
    xlim = data_limits(inertial[ok], log=True)
    x = np.logspace(np.log10(xlim[0]), np.log10(xlim[1]), 200)
    outside = draw_laws(ax, laws, bins, x, lambda i, p: i * np.sqrt(p / rho_p) / d, d, rho_p,
                        data_limits(bins.mu))
    ax.set_xscale("log")
    ax.set_xlim(*xlim)
    ax.set_xlabel("inertial number I = strain rate d / sqrt(p / rho_p) [1]")
    ax.set_ylabel("mu = |tau|/p [1]")
    ax.legend(fontsize=6)
    page.figure(fig, "mu_inertial.png", f"mu against the inertial number I ({source}; d = {1e3 * d:.3g} mm, "
                f"rho_p = {rho_p:.4g} kg/m^3), colour: pressure; each calibrated law at the quartile pressures "
                "(mu_of_I and the nonlocal model's local limit mu_s + b I depend on I alone, so their three "
                "curves coincide); the laws are clipped to the DEM data's view." + outside_note(outside))


# ---------------------------------------------------------------------------------------------
# The anisotropy transient and the evolution law (law.json claims.5_evolution).

def evolution_series(evo):
    """The series the evolution law was fitted to (law.json claims.5_evolution.data, written by
    shearband calibrate), or None and why not."""
    data = evo.get("data")
    if not data or not data.get("time"):
        return None, ("law.json has no claims.5_evolution.data (no /windows in fields.h5, or a law.json "
                      "from an older shearband calibrate): " + str(evo.get("status", "no claims.5_evolution")))
    series = {"t": np.array(data["time"], float), "strain": np.array(data["strain"], float),
              "a": np.array(data["anisotropy"], float)}
    se = data.get("anisotropy_stderr") or []
    series["a_stderr"] = np.array(se, float) if len(se) == len(series["t"]) else np.zeros_like(series["t"])
    return series, ""


def evolution_law(q, strain):
    """The closed form of da/dGamma = beta (a_ss - a): a = a_ss + (a_0 - a_ss) exp(-beta Gamma)."""
    return q["a_ss"] + (q["a_0"] - q["a_ss"]) * np.exp(-q["beta"] * strain)


def draw_evolution(a1, a2, series, q):
    """The windows against Gamma (a1, log) and time (a2), with the fitted law if q has it."""
    for ax, x in ((a1, series["strain"]), (a2, series["t"])):
        ax.errorbar(x, series["a"], yerr=series["a_stderr"], fmt="o", ms=2, color="k", lw=0.6,
                    label="DEM, mean over the band bins")
        ax.set_ylabel("anisotropy sigma_D/p [1]")
    positive = series["strain"][series["strain"] > 0]  # the log axis starts at the first strain > 0
    if all(k in q for k in ("beta", "a_ss", "a_0")) and positive.size > 1:
        s = np.geomspace(positive[0], positive[-1], 300)
        a1.plot(s, evolution_law(q, s), "C3-", lw=1.2, label="evolution law (fit)")
        a2.plot(series["t"], evolution_law(q, series["strain"]), "C3-", lw=1.2, label="evolution law (fit)")
        for ax in (a1, a2):
            ax.axhline(q["a_ss"], color="C3", lw=0.6, ls=":")
        if q["beta"] > 0:
            a1.axvline(1 / q["beta"], color="grey", lw=0.6, ls="--", label="1/beta")
    a1.set_xscale("log")
    a1.set_xlabel("accumulated strain Gamma [1]")
    a2.set_xlabel("time since the shear start [s]")
    a1.legend(fontsize=6)


def evolution_text(evo):
    """The fitted evolution law with its intervals, or why there is none."""
    q, unc = evo.get("parameters", {}), evo.get("uncertainty", {})
    if not all(k in q for k in ("beta", "a_ss", "a_0")):
        return "no evolution law in law.json: " + str(evo.get("status", "no claims.5_evolution")) + "."
    ci = lambda k: (unc.get(k, {}).get("ci95") or []) + [None, None]
    return "the fitted law da/dGamma = beta (a_ss - a) (line; dotted: a_ss): " + "; ".join(
        f"{k} = {text_number(q[k])} (95 %: {text_number(ci(k)[0])} .. {text_number(ci(k)[1])})"
        for k in ("beta", "a_ss", "a_0")) + "."


def fig_evolution(page, claims):
    title = "Anisotropy transient and evolution law"
    evo = claims.get("5_evolution", {})
    series, why = evolution_series(evo)
    if series is None:
        page.missing(title, "not available: " + why)
        return
    fig, axes = subplots(1, 2, (9, 3.3))
    draw_evolution(axes[0][0], axes[0][1], series, evo.get("parameters", {}))
    page.figure(fig, "evolution.png", "The anisotropy of every DEM time window, as shearband calibrate reduced it "
                "(" + str(evo.get("status", "")) + "; bars: standard error over the band bins) against the "
                "accumulated strain Gamma (the integral of the windows' mean strain rate) and against time; "
                + evolution_text(evo))


def fig_lower_envelope(page, claims):
    """Claims 3 and 4: the lowest anisotropy against the strain rate, with the rate scales against the span."""
    title = "Lower envelope of the anisotropy against the strain rate"
    c3 = claims.get("3_lower_envelope", {})
    span = c3.get("strain_rate_span", {})
    shape = span.get("envelope_shape") or []
    if "min" not in span:
        page.missing(title, "not available: law.json has no claims.3_lower_envelope.strain_rate_span with a "
                     "range (fewer than two moving bins, or a law.json from an older shearband calibrate)")
        return
    if not shape:
        page.missing(title, f"not available: no rate class holds 5 or more of the {span.get('moving_bins')} "
                     "moving bins")
        return
    g = np.array([s["gamma_dot"] for s in shape], dtype=float)
    a = np.array([s["a_lower"] for s in shape], dtype=float)
    fig, axes = subplots(1, 1, (5.6, 3.4))
    ax = axes[0][0]
    ax.axvspan(span["min"], span["max"], color="0.92", label="strain rates of the moving bins")
    tau = re.search(r"tau = ([0-9.]+)", str(c3.get("method", "")))
    ax.plot(g, a, "C0o", ms=4,
            label="lowest anisotropy per rate class" + (f" (quantile {float(tau.group(1)):.2g})" if tau else ""))
    q = c3.get("parameters") or {}
    mu = (c3.get("mu_law") or {}).get("gamma_dot_0") or {}
    scales = [v for v in (q.get("gamma_dot_0"), mu.get("value")) if isinstance(v, (int, float)) and v > 0]
    lo, hi = min([span["min"]] + scales) / 100, max([span["max"]] + scales) * 100
    x = np.logspace(np.log10(lo), np.log10(hi), 300)
    if all(isinstance(q.get(k), (int, float)) for k in ("a_max", "gamma_dot_0", "alpha")) and q["gamma_dot_0"] > 0:
        ax.plot(x, q["a_max"] * (1 - np.exp(-(x / q["gamma_dot_0"]) ** q["alpha"])), "C0-", lw=1,
                label="fitted lower envelope")
        ax.axvline(q["gamma_dot_0"], color="C0", ls="--", lw=0.8, label="gamma_dot_0, lower envelope")
    if isinstance(mu.get("value"), (int, float)) and mu["value"] > 0:
        ax.axvline(mu["value"], color="C3", ls=":", lw=1, label="gamma_dot_0, stretched-exponential mu law")
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    ax.set_xlabel("strain rate [1/s]")
    ax.set_ylabel("anisotropy sigma_D/p [1]")
    ax.legend(fontsize=6)
    status = c3.get("status") or c3.get("gamma_dot_0_position") or "fitted"
    page.figure(fig, "lower_envelope.png", "Claims 3 and 4: the lowest anisotropy of the calibration bins in "
                f"log-spaced classes of the strain rate (the moving bins span {text_number(span['min'], 3)} to "
                f"{text_number(span['max'], 3)} 1/s, {text_number(span.get('decades'), 3)} decades; grey), with "
                "the fitted envelope and the rate scales where they exist. A rate scale can be identified only "
                "where the envelope bends inside the grey span. Lower envelope: " + str(status) + ".")


def fig_sigma_rz(page, dem, claims):
    """Claim 6: sigma_rz over its standard error in every bin with samples, against a zero sigma_rz."""
    title = "sigma_rz against its standard errors"
    F = dem.fields
    if "sigma_rz" not in F or "sigma_rz_stderr" not in F:
        page.missing(title, "not available: fields.h5 has no sigma_rz and sigma_rz_stderr (a box, or fields "
                     "made by an older shearband)")
        return
    se = np.asarray(F["sigma_rz_stderr"], dtype=float)
    z = np.asarray(F["sigma_rz"], dtype=float)[se > 0] / se[se > 0]
    z = z[np.isfinite(z)]
    if z.size < 2:
        page.missing(title, "not available: fewer than 2 bins with a standard error of sigma_rz")
        return
    c6 = claims.get("6_sigma_rz", {})
    t = c6.get("threshold_abs_z")
    fig, axes = subplots(1, 1, (4.8, 3.2))
    ax = axes[0][0]
    lim = max(4.0, min(12.0, float(np.max(np.abs(z)))))
    ax.hist(np.clip(z, -lim, lim), bins=40, range=(-lim, lim), density=True, color="C0", alpha=0.7,
            label=f"{z.size} bins")
    x = np.linspace(-lim, lim, 200)
    # A zero sigma_rz over a standard error of B blocks: Student t with B - 1 degrees of freedom.
    nu = float(c6.get("blocks", 0)) - 1
    if nu >= 1:
        from math import lgamma, pi
        norm = np.exp(lgamma((nu + 1) / 2) - lgamma(nu / 2)) / np.sqrt(nu * pi)
        ax.plot(x, norm * (1 + x * x / nu) ** (-(nu + 1) / 2), "k-", lw=1,
                label=f"sigma_rz = 0 (Student t, {nu:g} degrees of freedom)")
    else:
        ax.plot(x, np.exp(-x * x / 2) / np.sqrt(2 * np.pi), "k-", lw=1, label="sigma_rz = 0 (unit normal)")
    if t:
        for sgn in (-1, 1):
            ax.axvline(sgn * t, color="grey", ls=":", lw=0.8)
    ax.set_xlabel("z = sigma_rz / its standard error")
    ax.set_ylabel("density")
    ax.legend(fontsize=7)
    verdict = c6.get("verdict", {})
    page.figure(fig, "sigma_rz.png", "Claim 6: sigma_rz in every bin of the DEM fields over its standard error "
                "(the spread of the block means), clipped to +-12; a zero sigma_rz gives the curve (dotted: the "
                f"threshold of law.json). Selected bins in law.json: fraction beyond "
                f"{text_number(c6.get('fraction_beyond'), 3)} (expected at most "
                f"{text_number((c6.get('expected_range') or [None, None])[1], 3)}), "
                f"mean z {text_number(c6.get('mean_z'), 3)}: "
                f"{ {True: 'consistent with zero', False: 'not consistent with zero'}.get(verdict.get('holds'), 'not tested')}.")


# ---------------------------------------------------------------------------------------------
# Cost, transfer, validation and history figures.

def fig_dem_cost(page, summary):
    curves = summary.get("dem", {}).get("cost_curves")
    if not curves:
        page.missing("DEM cost figure", "not in this summary (made by an older shearband compare)")
        return []
    systems = [(f"{c['label']} ({fmt(c.get('particles'))} particles)", c.get("rows", [])) for c in curves]
    fig, axes = subplots(1, 1, (4.8, 3.4))
    ax = axes[0][0]
    for k, (label, rows) in enumerate(systems):
        if not rows:
            continue
        x = [row["wall_s"] for row in rows]
        ax.loglog(x, [max(row["sigma_R_c_d"], 1e-3) for row in rows], "o-", ms=4, color=f"C{k}", label=f"R_c, {label}")
        ax.loglog(x, [max(row["sigma_W_d"], 1e-3) for row in rows], "s--", ms=4, color=f"C{k}", label=f"W, {label}")
    all_rows = [row for _, rows in systems for row in rows]
    if systems[0][1]:
        first = systems[0][1][0]
        xs = np.array([first["wall_s"], max(row["wall_s"] for row in all_rows)])
        ax.loglog(xs, first["sigma_R_c_d"] * np.sqrt(first["wall_s"] / xs), ":", color="grey", lw=0.8,
                  label="1/sqrt(cost)")
    ax.set_xlabel("DEM wall time of the averaging [s]")
    ax.set_ylabel("statistical error of the band [d]")
    ax.set_title("near the surface (z <= H - 2 d)", fontsize=9)
    ax.legend(fontsize=6)
    page.figure(fig, "dem_cost.png", "DEM cost against the statistical error of the band near the surface "
                "(summary.json dem.cost_curves, shearband compare): the standard deviation of the band fitted to "
                "non-overlapping groups of m time windows, against the DEM wall time of m windows; one curve per "
                "system size (output/size study sectors).")
    return [(label, row) for label, rows in systems for row in rows]


def fig_continuum_cost(page, summary):
    conv = summary.get("continuum_convergence", {})
    conv_rows = [row for row in conv.get("rows", []) if row.get("status") == 0 and "R_c_error_percent" in row]
    if not conv_rows:
        page.missing("Continuum cost figure", "summary.json has no continuum_convergence rows")
        return conv_rows
    fig, axes = subplots(1, 1, (4.8, 3.4))
    ax = axes[0][0]
    finest = max(x["n_dofs"] for x in conv_rows)
    for degree, marker in ((1, "o"), (2, "s")):
        rows = [row for row in conv_rows if row["degree"] == degree and row.get("n_dofs", 0) < finest]
        if not rows:
            continue
        t = [row["solve_seconds"] for row in rows]
        ax.loglog(t, [max(row["R_c_error_percent"], 1e-4) for row in rows], marker + "-", label=f"Q{degree}: R_c")
        ax.loglog(t, [max(row["W_error_percent"], 1e-4) for row in rows], marker + "--", label=f"Q{degree}: W")
    ax.axhline(1.0, color="grey", lw=0.6, ls=":")
    ax.set_xlabel("continuum solve time [s]")
    ax.set_ylabel("error against the finest mesh [%]")
    ax.legend(fontsize=7)
    page.figure(fig, "continuum_cost.png", f"Continuum cost against discretisation error ({conv.get('model')}): the "
                "surface band of each mesh against the finest (Q2, most refinements); dotted: 1 %.")
    return conv_rows


@functools.lru_cache(maxsize=None)
def fields_at(path):
    return shearband_io.load_fields(path)


def transfer_rows(name, t):
    rows = []
    for m, e in t.get("models", {}).items():
        sfc = e.get("surface", {})
        rows.append([name, fmt(1e3 * t["H"], 3), fmt(t["Omega"], 3), m, fmt(sfc.get("R_c_error_diameters"), 3),
                     fmt(sfc.get("R_c_error_percent"), 3), fmt(sfc.get("W_error_diameters"), 3),
                     fmt(sfc.get("W_error_percent"), 3), fmt(e.get("omega_over_Omega_error", {}).get("rms"), 3),
                     fmt(t.get("dem_omega_over_Omega_rms_vs_this_scene"), 3)])
    return rows


def fig_transfer(page, run_dir, summary):
    transfer = summary.get("transfer", {})
    if not transfer:
        return []
    rows = []
    fig, axes = subplots(1, 1, (4.8, 3.6))
    ax = axes[0][0]
    for k, (name, t) in enumerate(sorted(transfer.items())):
        tdir = os.path.join(run_dir, "transfer", name)
        colour = f"C{k}"  # one colour per scene, one line style per model
        fpath = os.path.join(tdir, "fields.h5")
        if os.path.exists(fpath) and fields_at(fpath).band:
            b = fields_at(fpath).band
            ax.plot(1e3 * b["R_c"], 1e3 * b["z"], "o", ms=3, color=colour, label=f"DEM {name}")
        for style, m in zip(("-", "--", ":", "-."), t.get("models", {})):
            pf = os.path.join(tdir, "predictions", m, "prediction.h5")
            if os.path.exists(pf) and fields_at(pf).band:
                pb = fields_at(pf).band
                ax.plot(1e3 * pb["R_c"], 1e3 * pb["z"], style, lw=0.8, color=colour, label=f"{m} {name}")
        rows += transfer_rows(name, t)
    ax.set_xlabel("R_c [mm]")
    ax.set_ylabel("z [mm]")
    ax.legend(fontsize=5)
    page.figure(fig, "transfer.png", "Calibrated on this scene, predicted on the transfer scenes: DEM band centres "
                "(points, the /band of each scene's fields.h5) and each model's (lines).")
    return rows


def fig_validation_profiles(page, run_dir, summary):
    """R_c(z), W(z) on every scene: DEM with standard errors, each model; grey: outside the rms heights."""
    scenes = [(summary["scene"]["name"] + " (calibration)", run_dir)]
    scenes += [(name, os.path.join(run_dir, "transfer", name)) for name in sorted(summary.get("transfer", {}))]
    scenes = [(n, sd) for n, sd in scenes if os.path.exists(os.path.join(sd, "fields.h5"))
              and fields_at(os.path.join(sd, "fields.h5")).band]
    if not scenes:
        page.missing("Validation profiles", "no scene of this run has a fields.h5 with a /band")
        return
    fig, axes = subplots(len(scenes), 2, (7.0, 2.6 * len(scenes)))
    for row, (name, sdir) in enumerate(scenes):
        fd = fields_at(os.path.join(sdir, "fields.h5"))
        band, Hs, ds = fd.band, fd.attrs["H"], fd.attrs["d_mean"]
        for col, (key, label) in enumerate((("R_c", "R_c [mm]"), ("W", "W [mm]"))):
            ax = axes[row][col]
            err = band.get(key + "_stderr", np.zeros_like(band[key]))
            ax.errorbar(1e3 * band[key], 1e3 * band["z"], xerr=1e3 * err, fmt="o", ms=3, color="k", lw=0.8,
                        label="DEM")
            for k, m in enumerate(sorted(summary.get("models") or {})):
                pf = os.path.join(sdir, "predictions", m, "prediction.h5")
                if os.path.exists(pf) and fields_at(pf).band:
                    ax.plot(1e3 * fields_at(pf).band[key], 1e3 * fields_at(pf).band["z"], "-", lw=0.9,
                            color=f"C{k}", label=m)
            ax.axhspan(0, 1e3 * 0.2 * Hs, color="0.9", zorder=0)
            ax.axhspan(1e3 * (Hs - 2 * ds), 1e3 * Hs, color="0.9", zorder=0)
            ax.set_xlabel(label)
            ax.set_ylabel("z [mm]")
            ax.set_title(name, fontsize=8)
            if row == 0 and col == 1:
                ax.legend(fontsize=6)
    page.figure(fig, "validation_profiles.png", "The validation matrix: R_c(z) and W(z) of the DEM (points, bars: "
                "block standard errors) and of each model calibrated on this scene (lines), on this scene and on each "
                "transfer scene; grey: heights outside 0.2 H <= z <= H - 2 d.")


def fig_band_history(page, summary):
    scenes = [(summary["scene"]["name"] + " (calibration)", summary.get("dem", {}).get("steadiness", {}))]
    scenes += [(n, t.get("dem_steadiness", {})) for n, t in sorted(summary.get("transfer", {}).items())]
    scenes = [(n, st) for n, st in scenes if st.get("history", {}).get("R_c_mean")]
    if not scenes:
        page.missing("Band history", "summary.json has no dem.steadiness.history")
        return
    fig, axes = subplots(1, 2, (7.0, 2.8))
    for k, (name, st) in enumerate(scenes):
        h = st["history"]
        for col, key in enumerate(("R_c_mean", "W_mean")):
            axes[0][col].plot(h["time"], 1e3 * np.array(h[key], dtype=float), "o-", ms=2.5, lw=0.8, color=f"C{k}",
                              label=name)
    for col, label in enumerate(("mean R_c [mm]", "mean W [mm]")):
        axes[0][col].set_xlabel("time since the shear start [s]")
        axes[0][col].set_ylabel(label)
    axes[0][1].legend(fontsize=6)
    page.figure(fig, "band_history.png", "The DEM band of successive chunks of time windows (chunk length in "
                "summary.json dem.steadiness.history), mean over the heights 0.2 H <= z <= H - 2 d that have a band "
                "in every chunk; the steadiness test compares the two halves of each scene's averaging interval.")


# ---------------------------------------------------------------------------------------------
# Tables.

# summary.json dem.run (dem_summary.json): label and unit of each entry, in this order.
RUN_ENTRIES = [
    ("mobile_particles", "mobile particles", "1"), ("glued_particles", "glued (wall) particles", "1"),
    ("simulated_time", "simulated time", "s"), ("time_step", "time step", "s"),
    ("steps_this_run", "time steps in this run", "1"), ("wall_seconds_this_run", "wall time of this run", "s"),
    ("particle_steps_per_second", "particle-steps per second", "1/s"), ("threads", "threads", "1"),
    ("load_balance", "load balance", ""), ("work_shares", "work share per thread", "1"),
    ("resumed", "resumed from a checkpoint", ""), ("averaging_samples", "averaging samples", "1"),
    ("list_builds", "neighbour-list builds", "1"), ("list_build_seconds", "neighbour-list build time", "s"),
    ("pair_force_seconds_per_thread", "pair-force time per thread", "s"),
    ("integrate_seconds_per_thread", "integration time per thread", "s"),
    ("wait_seconds_per_thread", "waiting time per thread", "s"),
    ("remote_seconds_per_thread", "remote-pair time per thread", "s"),
]


def dem_rows(run_info, dem):
    known = {k for k, _, _ in RUN_ENTRIES}
    rows = [[label, fmt(run_info[k]), unit] for k, label, unit in RUN_ENTRIES if k in run_info]
    rows += [[k, fmt(v), "-"] for k, v in run_info.items() if k not in known]
    A = dem.attrs
    if "averaging_start_time" in A and "averaging_end_time" in A:
        rows.append(["averaging interval", Raw(f"{to_html(fmt(A['averaging_start_time']))} .. "
                                               f"{to_html(fmt(A['averaging_end_time']))}"), "s"])
    for k, label in (("window_interval", "time-window length"), ("blocks", "blocks (standard errors)"),
                     ("samples", "samples averaged")):
        if k in A:
            rows.append([label, fmt(A[k]), dem.attr_units.get(k, "-")])
    if "time" in dem.windows:
        rows.append(["time windows in fields.h5", fmt(len(dem.windows["time"])), "1"])
    return rows


# Units and readable names of law.json claims entries beyond the law parameters.
CLAIM_UNITS = {"T": "s", "shear_path_d": "d", "from_evolution": "d", "from_lower_envelope": "d", "from_mu_law": "d",
               "fraction_above": "1", "reference_fraction_of_mu_above": "1", "ratio": "1", "bins_above": "1",
               "n": "1", "aic": "1", "rmse": "1", "cv_rmse": "1", "n_points": "1", "check_loss": "1",
               "cv_check_loss": "1", "aic_linear_minus_exponential": "1", "a_max_over_mean_yield_surface": "1"}
CLAIM_LABELS = {"T": "T, shear time at the end of the averaging", "shear_path_d": "s_0 / d",
                "from_evolution": "s_0 / d from the evolution law (1/beta)",
                "from_lower_envelope": "s_0 / d from the lower envelope", "from_mu_law": "s_0 / d from the mu law",
                "fraction_above": "fraction of bins above the envelope", "bins_above": "bins above mu_macro",
                "n": "bins", "reference_fraction_of_mu_above": "fraction of mu above its own envelope",
                "mu_macro_parameters": "mu_macro(p)", "mu_law": "mu law", "chosen": "form chosen",
                "aic_linear_minus_exponential": "AIC linear - exponential", "nonlinear": "nonlinear"}
CLAIM_TEXT = ("quantity", "law", "form", "definition", "mu_macro", "method", "interval_method", "status", "claim",
              "magnitude")
FIT_ENTRIES = ("rmse", "cv_rmse", "aic", "n_points")


def claim_unit(key):
    return shearband_io.PARAMETER_UNITS.get(key) or CLAIM_UNITS.get(key, "")


def claim_value_rows(key, v, unc=None, prefix=""):
    """Rows [quantity, value, 95 % interval, unit, note] of one claims entry."""
    label = prefix + CLAIM_LABELS.get(key, key)
    if isinstance(v, dict) and "value" in v:
        return [[label, fmt(v["value"]), interval(v.get("ci95")), claim_unit(key), ""]]
    if isinstance(v, dict) and key == "fit":
        return [[f"fit: {k}", fmt(v[k]), "-", claim_unit(k), ""] for k in FIT_ENTRIES if k in v]
    if isinstance(v, dict):
        unc = unc or {}
        sub = "" if key == "parameters" else label + ": "
        return [row for k, x in v.items() for row in claim_value_rows(k, x, unc.get(k), sub)]
    if isinstance(v, list) and all(isinstance(x, dict) and "form" in x for x in v):
        return [[f"{label}: {x['form']}, AIC", fmt(x.get("aic")), "-", "1", x.get("status", "")] for x in v]
    if isinstance(v, list) and not all(isinstance(x, (int, float)) or x is None for x in v):
        return []  # matrices and records: in law.json
    ci = unc.get("ci95") if isinstance(unc, dict) else None
    return [[label, fmt(v), interval(ci), claim_unit(key), ""]]


def verdict_rows(claims):
    """One row per claim: the seed's statement, our measure, value (95 % interval), holds."""
    rows = []
    for name, claim in claims.items():
        v = claim.get("verdict") if isinstance(claim, dict) else None
        if not v:
            continue
        # A measured value with no decision (e.g. an AIC difference below 2) is undecided.
        undecided = "not decided" if v.get("value") is not None else "not measured"
        holds = {True: "holds", False: "does not hold"}.get(v.get("holds"), undecided)
        value = fmt(v.get("value")) if v.get("value") is not None else "-"
        rows.append([re.sub(r"^(\d+)_.*", r"\1", name), v.get("seed", ""), v.get("measure", ""), value,
                     interval(v.get("ci95")) if v.get("ci95") else "-", holds, v.get("why", "")])
    return rows


def claims_html(claims):
    if not claims:
        return "<p>none recorded</p>"
    s = ""
    rows = verdict_rows(claims)
    if rows:
        s += table(rows, ["claim", "the seed", "our measure", "value", "95 % interval", "verdict", "why"])
    for name, claim in claims.items():
        title = re.sub(r"^(\d+)_", r"\1. ", name).replace("_", " ")
        s += f"<h3>{html.escape(title)}</h3>"
        if not isinstance(claim, dict):
            s += f"<p>{html.escape(str(claim))}</p>"
            continue
        notes = [f"{k}: {claim[k]}" for k in CLAIM_TEXT if isinstance(claim.get(k), str)]
        if notes:
            s += "<p>" + "<br>".join(html.escape(n) for n in notes) + "</p>"
        unc = claim.get("uncertainty", {})
        rows = [row for k, v in claim.items() if k not in CLAIM_TEXT and k not in ("uncertainty", "verdict")
                for row in claim_value_rows(k, v, unc if k == "parameters" else None)]
        if rows:
            s += table(rows, ["quantity", "value", "95 % interval", "unit", "note"])
    return s


def parameter_rows(laws):
    rows = []
    for name, law in laws.items():
        for k, v in law.parameters.items():
            u = law.uncertainty.get(k, {})
            ci = u.get("ci95") if isinstance(u, dict) else None
            rows.append([name, k, fmt(v), interval(ci) if ci else "-", law.units.get(k, "")])
    return rows


def model_rows(models):
    rows = []
    for name, m in models.items():
        s, e, solver = m.get("surface", {}), m.get("omega_over_Omega_error", {}), m.get("solver", {})
        mm = lambda x: None if x is None else 1e3 * x
        rows.append([name, fmt(mm(s.get("R_c_model"))), fmt(s.get("R_c_error_diameters"), 3),
                     fmt(s.get("R_c_error_percent"), 3), fmt(mm(s.get("W_model"))), fmt(s.get("W_error_diameters"), 3),
                     fmt(s.get("W_error_percent"), 3), fmt(e.get("rms"), 3), fmt(solver.get("newton_iterations")),
                     fmt(solver.get("solve_seconds"), 3)])
    return rows


def matrix_rows(summary):
    """The validation matrix: every model on this scene and each transfer scene (summary models.*.validation)."""
    rows = []
    scenes = [(summary["scene"]["name"] + " (calibration)", summary.get("models") or {})]
    scenes += [(name, t.get("models", {})) for name, t in sorted(summary.get("transfer", {}).items())]
    for name, models in scenes:
        for m, e in models.items():
            v = e.get("validation", {})
            if not v.get("heights"):
                continue
            W = fmt(v.get("W_rms_percent"), 3)
            if v.get("W_mesh_converged") is False:  # a width set by the mesh is no error figure
                W = f"not converged in the mesh ({fmt(v.get('W_mesh_change_percent'), 2)} % per refinement)"
            rows.append([name, m, fmt(v.get("R_c_rms_diameters"), 3), W,
                         fmt(e.get("omega_over_Omega_error", {}).get("rms_interior"), 3), fmt(v.get("heights")),
                         fmt(v.get("dem_R_c_stderr_median_diameters"), 2), fmt(v.get("dem_W_stderr_median_percent"), 2),
                         fmt(v.get("W_mesh_change_percent"), 2),
                         "yes" if v.get("meets_targets") else v.get("misses_targets_by", "-")])
    return rows


def steady_scenes(summary):
    scenes = [(summary["scene"]["name"] + " (calibration)", summary.get("dem", {}).get("steadiness", {}))]
    return scenes + [(n, t.get("dem_steadiness", {})) for n, t in sorted(summary.get("transfer", {}).items())]


def steady_rows(summary):
    """Is each scene's DEM band steady over its averaging interval (summary dem.steadiness)?"""
    pm = lambda v, e: Raw(f"{to_html(fmt(v, 2))} &plusmn; {to_html(fmt(e, 2))}")
    rows = []
    for name, st in steady_scenes(summary):
        if "heights" in st:
            rows.append([name, fmt(st.get("windows")),
                         pm(st.get("mean_R_c_drift_diameters"), st.get("mean_R_c_drift_stderr_diameters")),
                         pm(st.get("mean_W_drift_percent"), st.get("mean_W_drift_stderr_percent")),
                         fmt(st.get("mean_abs_z_R_c"), 2), fmt(st.get("mean_abs_z_W"), 2),
                         f"{st.get('heights_drifting_beyond_2_stderr')} of {st.get('heights')}",
                         "yes" if st.get("steady") else "no"])
        elif st:
            rows.append([name, "-", "-", "-", "-", "-", str(st.get("status", "")), "unknown"])
    return rows


def fill_rows(summary):
    """Does each scene's DEM packing fill the cell the continuum solves (summary dem.fill_height)?"""
    scenes = [(summary["scene"]["name"] + " (calibration)", summary.get("dem", {}).get("fill_height", {}))]
    scenes += [(n, t.get("dem_fill_height", {})) for n, t in sorted(summary.get("transfer", {}).items())]
    rows = []
    for name, f in scenes:
        if f.get("status") == "ok":
            rows.append([name, fmt(1e3 * f["nominal_m"], 3), fmt(1e3 * f["measured_m"], 3),
                         fmt(f.get("difference_diameters"), 2),
                         "yes" if f.get("matches") else "NO: the predictions are for another cell"])
        elif f:
            rows.append([name, fmt(1e3 * f.get("nominal_m", float("nan")), 3), "-", "-", str(f.get("status", ""))])
    return rows


def references(summary, models):
    """The publications of the band measure and of the models in this report."""
    refs = summary.get("references") or {}
    cited = list(refs.get("band", []))
    for m in sorted(models):
        cited += [r for r in refs.get("models", {}).get(m, []) if r not in cited]
    if not cited:
        return ""
    return "<h2>References</h2><ul>" + "".join(f"<li>{html.escape(r)}</li>" for r in cited) + "</ul>"


# ---------------------------------------------------------------------------------------------

def load(run_dir):
    try:
        run = shearband_io.load_run(run_dir)
    except shearband_io.RunFileError as e:
        raise SystemExit(f"report.py: {e}")
    if run.summary is None:
        raise SystemExit(f"report.py: {os.path.join(run_dir, 'summary.json')}: missing (run shearband compare DIR)")
    return run


def draw_figures(page, run, models, claims):
    """Every figure, in the page's order; returns the rows of the cost and transfer tables."""
    summary, dem = run.summary, run.fields
    preds = {m: run.predictions[m] for m in models if m in run.predictions}
    laws = {m: run.laws[m] for m in models if m in run.laws}
    no_prediction = [m for m in models if m not in preds]
    if no_prediction:
        page.missing("Predictions not found", f"summary.json names {', '.join(no_prediction)}, but "
                     f"{os.path.join(run.directory, 'predictions')} has no prediction.h5 for them")
    fig_omega_maps(page, dem, preds)
    fig_dem_maps(page, dem)
    fig_profiles(page, dem, preds)
    fig_band(page, dem, preds, summary)
    bins = fig_calibration(page, dem, laws, claims)
    fig_inertial(page, dem, laws, bins)
    fig_lower_envelope(page, claims)
    fig_evolution(page, claims)
    fig_sigma_rz(page, dem, claims)
    rows = {"cost": fig_dem_cost(page, summary), "convergence": fig_continuum_cost(page, summary),
            "transfer": fig_transfer(page, run.directory, summary)}
    fig_validation_profiles(page, run.directory, summary)
    fig_band_history(page, summary)
    page.remove_stale()
    return rows


def head_html(run, models):
    """The title, the scene, the DEM run, the validation matrix, steadiness and the models."""
    summary, A = run.summary, run.fields.attrs
    best_model = run.law.model if run.law else "-"
    best_rule = run.law.fit.get("selected_by", "-") if run.law else "no law.json"
    m_rows, s_rows, f_rows = matrix_rows(summary), steady_rows(summary), fill_rows(summary)
    failed = [[k, v.get("message", "")] for k, v in summary.get("stages", {}).items()
              if v.get("status") not in ("done", "")]
    name = html.escape(summary["scene"]["name"])
    rule = next((st.get("steady_rule", "") for _, st in steady_scenes(summary) if st.get("steady_rule")), "")
    return f"""<!DOCTYPE html><html><head><meta charset="utf-8"><title>shearband report: {name}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:1em auto}}table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #bbb;padding:2px 6px}}img{{max-width:100%}}p.missing{{background:#f4f4f4;padding:4px}}</style></head><body>
<h1>shearband validation report</h1>
<p>Scene <b>{name}</b> ({html.escape(summary['scene']['geometry'])}, H = {1e3*A['H']:.1f} mm,
R_s = {1e3*A['R_s']:.1f} mm, d = {1e3*A['d_mean']:.2f} mm); {html.escape(summary['source']['program'])}; summary of
{html.escape(summary['source']['date'])}; report made {datetime.datetime.utcnow().strftime('%Y-%m-%d %H:%M UTC')} with Python
{platform.python_version()}, matplotlib {matplotlib.__version__}, h5py {h5py.__version__}. Figures: PNG at {PNG_DPI} dpi;
click one for its SVG.</p>
<h2>DEM</h2>
{table(dem_rows(summary.get("dem", {}).get("run", {}), run.fields), ["quantity", "value", "unit"])}
<h2>Validation matrix</h2><p>Calibrated on this scene only (law.json: <b>{html.escape(str(best_model))}</b>,
{html.escape(str(best_rule))}); the transfer scenes are only predicted. Band errors rms over 0.2 H &le; z &le; H - 2 d;
the DEM's median standard errors of the band beside them.</p>
{table(m_rows, ["scene", "model", "R_c rms [d]", "W rms [%]", "omega/Omega rms (2 d inside)", "heights", "DEM R_c stderr [d]", "DEM W stderr [%]", "W change, mesh refined once less [%]", "targets (0.5 d, 10 %)"]) if m_rows else "<p>no band to compare</p>"}
<h3>Is the DEM band steady?</h3><p>The erf band of the first and the second half of the time windows in the
averaging interval; drift = second - first (mean over 0.2 H &le; z &le; H - 2 d), |z| = |drift| / its standard error.</p>
{table(s_rows, ["scene", "windows", "R_c drift [d]", "W drift [%]", "mean |z| R_c", "mean |z| W", "heights beyond 2 stderr", "steady"]) if s_rows else "<p>no time windows in fields.h5</p>"}
<p>Steady: {html.escape(rule)}; standard errors from a jackknife over blocks of averaging/block interval.</p>
<h3>Does the DEM fill the continuum's cell?</h3><p>The continuum solves a cell of the scene's fill height H; the DEM's
packing fills the height its density says (from the bottom of the last bin at 90 % of the bulk density or more up, the
filled fraction of that bin and of those above). Within 0.5 d, the validation target on R_c.</p>
{table(f_rows, ["scene", "H [mm]", "DEM fills [mm]", "difference [d]", "matches"]) if f_rows else "<p>no density in fields.h5</p>"}
<h2>Models against the DEM (at the highest common band height)</h2>
{table(model_rows(models), ["model", "R_c [mm]", "dR_c [d]", "dR_c [%]", "W [mm]", "dW [d]", "dW [%]", "omega/Omega rms", "Newton its", "solve [s]"])}
<p>Best model by the bin-wise omega/Omega error: <b>{html.escape(summary.get('best_model_by_omega_error', '-'))}</b>.</p>
{('<h3>Stages that did not produce a model</h3>' + table(failed, ['stage', 'message'])) if failed else ''}
"""


def tail_html(run, models, claims, rows):
    """The tables after the figures: parameters, claims, cost, transfer, stages, references."""
    summary = run.summary
    laws = {m: run.laws[m] for m in models if m in run.laws}
    s = "<h2>Calibrated parameters (95 % intervals)</h2>" + table(
        parameter_rows(laws), ["model", "parameter", "value", "95 % interval", "unit"])
    s += ("<h2>The seed's claims (law.json)</h2><p>Measured on the DEM fields by shearband calibrate; "
          "s_0 / d in particle diameters.</p>" + claims_html(claims))
    if rows["cost"]:
        s += "<h2>DEM cost against the statistical error of the band</h2>" + table(
            [[label, fmt(row["simulated_s"], 3), fmt(row["wall_s"], 3), f"{row['fitted']} of {row['groups']}",
              fmt(row["sigma_R_c_d"], 3), fmt(row["sigma_W_d"], 3)] for label, row in rows["cost"]],
            ["system", "averaging time [s]", "DEM wall time [s]", "groups fitted", "sigma R_c [d]", "sigma W [d]"])
    if rows["convergence"]:
        s += "<h2>Continuum cost against discretisation error</h2>" + table(
            [[fmt(row["degree"]), fmt(row["refinements"]), fmt(row.get("n_dofs")), fmt(row.get("solve_seconds"), 3),
              fmt(row.get("R_c_error_percent"), 3), fmt(row.get("W_error_percent"), 3),
              fmt(row.get("omega_over_Omega_rms_error"), 3)] for row in rows["convergence"]],
            ["degree", "refinements", "dofs", "solve [s]", "R_c error [%]", "W error [%]", "omega/Omega rms"])
    s += "<h2>Calibrate here, predict there</h2>"
    if rows["transfer"]:
        s += ("<p>Errors of the predictions with this scene's laws on the transfer scenes (at their highest common "
              "band height); the last column: the rms difference of the transfer scene's DEM omega/Omega from this "
              "scene's (same grid only: the rotation-rate collapse).</p>" +
              table(rows["transfer"], ["scene", "H [mm]", "Omega [1/s]", "model", "dR_c [d]", "dR_c [%]", "dW [d]",
                                       "dW [%]", "omega/Omega rms", "DEM rms vs this scene"]))
    else:
        s += "<p>No transfer scenes in this run (shearband run SCENE.prm --transfer OTHER.prm,...).</p>"
    stage_rows = [[k, v.get("status", ""), fmt(v.get("wall_seconds"), 3)] for k, v in summary.get("stages", {}).items()]
    s += "<h2>Stages</h2>" + table(stage_rows, ["stage", "status", "wall time [s]"])
    return s + references(summary, models) + "</body></html>\n"


def main():
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    run = load(sys.argv[1])
    out = os.path.join(run.directory, "report")
    os.makedirs(out, exist_ok=True)
    models = run.summary.get("models") or {}
    chosen = run.law or next(iter(run.laws.values()), None)
    claims = chosen.claims if chosen else {}
    page = Page(out)
    rows = draw_figures(page, run, models, claims)
    tmp = os.path.join(out, "index.html.tmp")
    with open(tmp, "w") as fh:
        fh.write(head_html(run, models) + page.html() + tail_html(run, models, claims, rows))
    os.replace(tmp, os.path.join(out, "index.html"))


if __name__ == "__main__":
    main()
