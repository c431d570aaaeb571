#!/usr/bin/python3
"""The fields and the band of fast runs against a reference run, measured against a replica.

    shortcut_compare.py REF_DIR REPLICA_DIR FAST_DIR [FAST_DIR]... [--realizations=DIR,DIR...] [--pooled]

Each DIR holds the fields.h5 of shearband dem on the same geometry and bins; REPLICA is the
reference's settings with another packing (another dem/seed). Per quantity, bin by bin,
z = (Q_run - Q_ref) / sqrt(se_run^2 + se_ref^2), with se the block standard errors, over the bins
where both runs have a value and se > 0. Velocities are compared as omega/Omega, so that runs at
different rotation rates compare as dimensionless fields.

The block standard errors hold the fluctuations in time of one run, not the spread between two
packings: where the packing rests, its structure and its stresses stay as they were made and the
blocks agree far better than two packings do (the replica's rms z says how much: about 1-2 in the
band, 5 and more at rest). So the replica is the yardstick, on the differences themselves: a fast
run is "within" on a quantity when its rms differences from the reference and from the replica
are both at most the replica's rms difference from the reference times sqrt(F),
F = exp(1.645 sqrt(4 / n_eff)), the one-sided 95 % bound of a ratio of two variances with n_eff
degrees of freedom each, n_eff = bins / 4 (neighbouring bins are correlated: a particle spans about
one bin). A shift of the whole field counts in the rms. The mean differences (fast run and replica,
each minus the reference) are printed beside it, not tested: a shift of the band moves all its bins
at once, so one replica cannot say how far a mean may stray.
Measured on the quick cell (bench/notes/2026-12-21-modelling-shortcuts.md): judged this way
against a second replica, the first replica fails 4 of 12 rows, because the rms difference between
two realizations varies a lot from pair to pair. So a "no" near its bound is not evidence; a row
far beyond it, or a shift of the band's stress ratio beyond the spread of several realizations, is.
A fast run must not share the reference's packing (its seed), or it is favoured where the
packing rests. Quantities: the fields on all bins and on the band's bins (0.05 < omega/Omega <
0.95 in the reference), and R_c, W of the band fit per height (n_eff = heights / 2).
With --pooled the fast runs are realizations of one shortcut (other packings, the same settings):
their mean band stress ratios against the realizations' mean, with Welch's standard error, t and
degrees of freedom.
"""
import math
import sys

import h5py
import numpy as np

FIELDS = ["density", "omega_over_Omega", "pressure", "mu", "anisotropy"]


def load(d):
    f = h5py.File(f"{d}/fields.h5", "r")
    q = {k: f["fields"][k][()] for k in f["fields"]}
    for k in ("R_c", "W"):
        if "band" in f and k in f["band"]:
            q["band " + k] = f["band"][k][()]
            q["band " + k + "_stderr"] = f["band"][k + "_stderr"][()]
    return {"dir": d, "attrs": dict(f.attrs), "q": q}


def pair(ref, run, name, region):
    """Differences and z of RUN against REF on one quantity and region, or None."""
    a, b = ref["q"].get(name), run["q"].get(name)
    sa, sb = ref["q"].get(name + "_stderr"), run["q"].get(name + "_stderr")
    if any(x is None for x in (a, b, sa, sb)) or a.shape != b.shape:
        return None
    m = np.isfinite(a) & np.isfinite(b) & np.isfinite(sa) & np.isfinite(sb) & (sa > 0) & (sb > 0)
    if region is not None and a.ndim == 2:
        m &= region
    diff = b[m] - a[m]
    return {"n": int(m.sum()), "diff": diff, "z": diff / np.sqrt(sa[m] ** 2 + sb[m] ** 2),
            "scale": float(np.median(np.abs(a[m]))) if m.any() else float("nan")}


def rms(x):
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def quantities(ref):
    w = ref["q"]["omega_over_Omega"]
    band = np.isfinite(w) & (w > 0.05) & (w < 0.95)
    rows = [(f, "all bins", None) for f in FIELDS] + [(f, "band bins", band) for f in FIELDS]
    return rows + [("band R_c", "heights", None), ("band W", "heights", None)]


def band_inertial(run):
    """Median and 90th percentile of the inertial number where 0.1 < omega/Omega < 0.9."""
    w, i = run["q"].get("omega_over_Omega"), run["q"].get("inertial_number")
    m = np.isfinite(w) & np.isfinite(i) & (w > 0.1) & (w < 0.9)
    return (float(np.median(i[m])), float(np.percentile(i[m], 90))) if m.any() else (float("nan"),) * 2


def describe(run):
    i50, i90 = band_inertial(run)
    return (f"{run['dir']}: Omega {run['attrs']['Omega']:.4g} rad/s, {int(run['attrs'].get('blocks', 0))} blocks, "
            f"inertial number in the band: median {i50:.2e}, 90th percentile {i90:.2e}")


def band_means(ref, realizations, runs, pooled=False):
    """The band's stress ratios sum |tau| / sum p and sum sigma_D / sum p over the reference's band bins
    (pressure-weighted: a plain mean of mu over the bins is ruled by the few bins at the free surface,
    where p is near 0 and mu is noise) of each run, against the mean and the standard deviation over
    the realizations at the reference's settings."""
    w = ref["q"]["omega_over_Omega"]
    band = np.isfinite(w) & (w > 0.05) & (w < 0.95)

    def means(run):
        out = []
        p = run["q"]["pressure"][band]
        for name in ("shear_stress", "deviator"):
            q = run["q"][name][band]
            ok = np.isfinite(q) & np.isfinite(p)
            out.append(float(np.sum(q[ok]) / np.sum(p[ok])))
        return out

    real = np.array([means(r) for r in realizations])
    centre, sd = real.mean(axis=0), real.std(axis=0, ddof=1)
    print(f"\nThe band's stress ratios over the reference's {int(band.sum())} band bins; {len(realizations)} "
          f"realizations at the reference's settings: sum |tau| / sum p {centre[0]:.4f} (sd {sd[0]:.4f}), "
          f"sum sigma_D / sum p {centre[1]:.4f} (sd {sd[1]:.4f}); "
          f"the sd of {len(realizations)} values is a t variable of {len(realizations) - 1} degrees of freedom.\n")
    print("| run | sum abs tau / sum p | against the realizations | sum sigma_D / sum p | against the realizations |")
    print("|---|---|---|---|---|")
    for r in realizations + runs:
        m = means(r)
        cells = [f"{m[k]:.4f} | {100 * (m[k] / centre[k] - 1):+.1f} % ({(m[k] - centre[k]) / sd[k]:+.1f} sd)"
                 for k in range(2)]
        print(f"| {r['dir'].rstrip('/').split('/')[-1]} | " + " | ".join(cells) + " |")
    if pooled and len(runs) >= 2:
        fast = np.array([means(r) for r in runs])
        print(f"\nPooled: the {len(runs)} fast runs against the {len(realizations)} realizations (Welch).\n")
        print("| ratio | fast mean (sd) | realizations' mean (sd) | difference | standard error | t | degrees of freedom |")
        print("|---|---|---|---|---|---|---|")
        # The band's centre and width, each run's mean over the heights where every run has them.
        every = realizations + runs
        for name in ("band R_c", "band W"):
            ok = np.logical_and.reduce([np.isfinite(r["q"].get(name, np.array([np.nan]))) for r in every])
            col = lambda rs: [float(np.mean(r["q"][name][ok])) if ok.any() else float("nan") for r in rs]
            fast = np.column_stack([fast, col(runs)])
            real = np.column_stack([real, col(realizations)])
        labels = ("sum abs tau / sum p", "sum sigma_D / sum p", "band R_c, mean over heights [m]",
                  "band W, mean over heights [m]")
        for k, label in enumerate(labels):
            a, b = fast[:, k], real[:, k]
            va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
            se = math.sqrt(va + vb)
            dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
            d = a.mean() - b.mean()
            print(f"| {label} | {a.mean():.5g} ({a.std(ddof=1):.2g}) | {b.mean():.5g} ({b.std(ddof=1):.2g}) | "
                  f"{100 * d / b.mean():+.2f} % | {100 * se / b.mean():.2f} % | {d / se:+.2f} | {dof:.1f} |")


def main(argv):
    extra = [a.split("=", 1)[1] for a in argv if a.startswith("--realizations=")]
    pooled = "--pooled" in argv
    argv = [a for a in argv if not a.startswith("--realizations=") and a != "--pooled"]
    if len(argv) < 4:
        sys.exit(__doc__)
    ref, replica = load(argv[1]), load(argv[2])
    runs = [load(d) for d in argv[3:]]
    realizations = [ref, replica] + [load(d) for e in extra for d in e.split(",") if d]
    for r in [ref, replica] + runs:
        print(describe(r))
    names = [r["dir"].rstrip("/").split("/")[-1] for r in runs]
    print("\nPer quantity: bins n; the replica's rms z and rms difference from the reference; the bound on "
          "the ratios; the replica's mean difference over its rms difference; per fast run: its rms "
          "differences from the reference and from the replica over the replica's, its mean difference "
          "from the reference over the same, within.\n")
    print("| quantity | region | n | replica rms z | replica rms diff | bound | replica mean | " +
          " | ".join(f"{n}" for n in names) + " |")
    print("|---|---|---|---|---|---|---|" + "---|" * len(names))
    for name, label, region in quantities(ref):
        rep = pair(ref, replica, name, region)
        if rep is None or rep["n"] < 4:
            print(f"| {name} | {label} | - | missing | | | | " + " | ".join("" for _ in names) + " |")
            continue
        n_eff = rep["n"] / (2 if name.startswith("band ") else 4)
        bound = math.sqrt(math.exp(1.645 * math.sqrt(4 / n_eff)))
        rep_d = rms(rep["diff"])
        cells = []
        for run in runs:
            p, q = pair(ref, run, name, region), pair(replica, run, name, region)
            if p is None or q is None or p["n"] < 4:
                cells.append("missing")
                continue
            r1, r2 = rms(p["diff"]) / rep_d, rms(q["diff"]) / rep_d
            ok = max(r1, r2) <= bound
            cells.append(f"{r1:.2f}, {r2:.2f}, {float(np.mean(p['diff'])) / rep_d:+.2f}, "
                         f"{'yes' if ok else '**no**'}")
        print(f"| {name} | {label} | {rep['n']} | {rms(rep['z']):.3g} | {rep_d:.3g} | {bound:.2f} | "
              f"{float(np.mean(rep['diff'])) / rep_d:+.2f} | " + " | ".join(cells) + " |")
    if len(realizations) >= 3:
        band_means(ref, realizations, runs, pooled)

if __name__ == "__main__":
    main(sys.argv)
