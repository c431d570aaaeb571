#!/usr/bin/python3
"""The seed's claims, measured on a fields.h5 of a ring cell (DESIGN.md §4, issue #3).

  /usr/bin/python3 scripts/fields_claims.py RUN/fields.h5 [--json OUT.json]

Bins used ("interior"): at least two mean diameters from the inner and outer walls,
above two diameters from the bottom and two below the fill height, with matter
(density > 0) and p > 0. "In the band": interior and 0.1 < omega/Omega < 0.9.
mu_macro: the median of mu = |tau|/p over the band bins in the top quartile of
the strain rate (the saturated, steadily flowing part of the band).
Prints R_c(z), W(z) with their errors and fit residuals, |sigma_rz|/|tau|, the
co-axiality measures and the fraction of interior bins with sigma_D/p > mu_macro.
"""
import argparse
import json

import numpy as np

import shearband_io


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("fields")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args()
    try:
        data = shearband_io.load_fields(args.fields)
    except shearband_io.RunFileError as e:
        raise SystemExit(f"fields_claims.py: {e}")
    r, z, F, band, A = data.r, data.z, data.fields, data.band, data.attrs
    if not band:
        raise SystemExit(f"fields_claims.py: {args.fields} has no /band (no omega/Omega averaged?)")
    if A["coordinates"] != "rz":
        raise SystemExit("fields_claims.py: needs a ring cell (coordinates rz)")
    for need in ("pressure", "sigma_rz", "shear_stress", "anisotropy", "mu", "coaxiality"):
        if need not in F:
            raise SystemExit(f"fields_claims.py: {args.fields} has no /fields/{need} (no contacts averaged?)")
    d, H, Ri, Ro, Rs = A["d_mean"], A["H"], A["R_i"], A["R_o"], A["R_s"]
    R, Z = np.meshgrid(r, z)
    p = F["pressure"]
    interior = ((R > Ri + 2 * d) & (R < Ro - 2 * d) & (Z > 2 * d) & (Z < H - 2 * d)
                & (F["density"] > 0) & np.isfinite(p) & (p > 0))
    w = F["omega_over_Omega"]
    in_band = interior & (w > 0.1) & (w < 0.9)
    out = {"bins_interior": int(interior.sum()), "bins_band": int(in_band.sum())}

    # Band profile.
    # The errors and residuals of the band are optional in the layout: NaN without them.
    nan = np.full(band["z"].shape, np.nan)
    rows = []
    for k, zz in enumerate(band["z"]):
        if np.isfinite(band["R_c"][k]):
            rows.append({"z": float(zz), "R_c": float(band["R_c"][k]),
                         "R_c_stderr": float(band.get("R_c_stderr", nan)[k]), "W": float(band["W"][k]),
                         "W_stderr": float(band.get("W_stderr", nan)[k]), "residual": float(band.get("residual", nan)[k])})
    out["band"] = rows
    # Fenistein & van Hecke at the surface: (R_s - R_c)/R_s = (H/R_s)^(5/2).
    out["R_c_surface_fenistein_van_hecke"] = float(Rs * (1 - (H / Rs) ** 2.5))

    tau = F["shear_stress"]
    ratio = np.abs(F["sigma_rz"][in_band]) / tau[in_band]
    out["sigma_rz_over_tau_band_median"] = float(np.median(ratio))
    out["sigma_rz_over_tau_band_mean"] = float(np.mean(ratio))
    for name in ("sigma_rphi", "sigma_phiz", "sigma_rz"):
        out[f"abs_{name}_band_mean"] = float(np.mean(np.abs(F[name][in_band])))
    for name in ("coaxiality", "principal_misalignment", "neutral_misalignment"):
        v = F[name][in_band]
        v = v[np.isfinite(v)]
        out[f"{name}_band_median"] = float(np.median(v))
        out[f"{name}_band_p10_p90"] = [float(np.percentile(v, 10)), float(np.percentile(v, 90))]

    rate = F["strain_rate"]
    fast = in_band & (rate >= np.nanpercentile(rate[in_band], 75))
    mu_macro = float(np.median(F["mu"][fast]))
    a = F["anisotropy"][interior]
    out["mu_macro"] = mu_macro
    out["mu_macro_bins"] = int(fast.sum())
    out["fraction_anisotropy_above_mu_macro"] = float(np.mean(a > mu_macro))
    out["anisotropy_interior_max"] = float(np.max(a))
    out["anisotropy_band_median"] = float(np.median(F["anisotropy"][in_band]))
    out["mu_band_median"] = float(np.median(F["mu"][in_band]))

    print(f"{args.fields}: {out['bins_interior']} interior bins, {out['bins_band']} in the band")
    print("   z [mm]   R_c [mm]   +-      W [mm]   +-     rms residual")
    for row in rows:
        print(f"  {1e3*row['z']:6.1f}   {1e3*row['R_c']:7.2f}  {1e3*row['R_c_stderr']:5.2f}   {1e3*row['W']:6.2f}"
              f"  {1e3*row['W_stderr']:5.2f}    {row['residual']:.3f}")
    print(f"Fenistein & van Hecke R_c at the surface: {1e3*out['R_c_surface_fenistein_van_hecke']:.2f} mm")
    print(f"|sigma_rz|/|tau| in the band: median {out['sigma_rz_over_tau_band_median']:.3f}, "
          f"mean {out['sigma_rz_over_tau_band_mean']:.3f}; mean |s_rphi| {out['abs_sigma_rphi_band_mean']:.3g}, "
          f"|s_phiz| {out['abs_sigma_phiz_band_mean']:.3g}, |s_rz| {out['abs_sigma_rz_band_mean']:.3g} Pa")
    print(f"co-axiality -dev(s):D/|dev s||D| in the band: median {out['coaxiality_band_median']:.3f} "
          f"(10-90 %: {out['coaxiality_band_p10_p90'][0]:.3f} .. {out['coaxiality_band_p10_p90'][1]:.3f})")
    print(f"angle major stress / compressive strain-rate direction: median {out['principal_misalignment_band_median']:.1f} deg;"
          f" middle stress / neutral direction: median {out['neutral_misalignment_band_median']:.1f} deg")
    print(f"mu_macro = {mu_macro:.4f} (median mu over {out['mu_macro_bins']} fastest band bins); "
          f"fraction of interior bins with sigma_D/p > mu_macro: {out['fraction_anisotropy_above_mu_macro']:.3f}; "
          f"max sigma_D/p {out['anisotropy_interior_max']:.3f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
