#!/usr/bin/python3
"""The validation matrix of the flow calibration from compare's summary.json files: for each
scene and law, the band errors rms over 0.2 H <= z <= H - 2 d (the issue #16 targets), the W
change on the mesh refined once less, the omega/Omega rms over the bins 2 d inside, the DEM's
median standard errors; then whether each scene's DEM band is steady.

  /usr/bin/python3 bench/flow_matrix.py NAME=DIR ...
DIR holds summary.json (shearband compare DIR). Prints markdown tables."""
import json
import sys


def fmt(x, digits):
    return "-" if x is None else f"{x:.{digits}f}"


def main(argv):
    runs = [(a.split("=", 1)[0], json.load(open(a.split("=", 1)[1] + "/summary.json"))) for a in argv]
    print("| scene | law | R_c rms [d] | W rms [%] | W change, mesh r-1 [%] | omega/Omega rms (2 d inside) | heights "
          "| DEM R_c stderr [d] | DEM W stderr [%] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, s in runs:
        for law, m in sorted((s.get("models") or {}).items()):
            v = m.get("validation", {})
            if not v.get("heights"):
                print(f"| {name} | {law} | no common band height | | | | | | |")
                continue
            w = fmt(v.get("W_rms_percent"), 1)
            if v.get("W_mesh_converged") is False:
                w = "mesh-set (" + w + ")"
            print(f"| {name} | {law} | {fmt(v.get('R_c_rms_diameters'), 2)} | {w} | "
                  f"{fmt(v.get('W_mesh_change_percent'), 1)} | "
                  f"{fmt(m.get('omega_over_Omega_error', {}).get('rms_interior'), 3)} | {v['heights']} | "
                  f"{fmt(v.get('dem_R_c_stderr_median_diameters'), 2)} | {fmt(v.get('dem_W_stderr_median_percent'), 1)} |")
    print()
    print("| scene | R_c drift [d] | W drift [%] | steady | surface R_c, W [mm] | Fenistein-van Hecke R_c [mm] |")
    print("|---|---|---|---|---|---|")
    for name, s in runs:
        st = s.get("dem", {}).get("steadiness", {})
        band = s.get("dem", {}).get("band", {})
        top = [(z, r, w) for z, r, w in zip(band.get("z", []), band.get("R_c", []), band.get("W", [])) if r is not None]
        surface = f"{1e3 * top[-1][1]:.1f}, {1e3 * top[-1][2]:.1f}" if top else "-"
        if "heights" not in st:
            print(f"| {name} | {st.get('status', '-')} | | | {surface} | |")
            continue
        print(f"| {name} | {st['mean_R_c_drift_diameters']:+.2f} +- {st['mean_R_c_drift_stderr_diameters']:.2f} | "
              f"{st['mean_W_drift_percent']:+.1f} +- {st['mean_W_drift_stderr_percent']:.1f} | "
              f"{'yes' if st['steady'] else 'no'} | {surface} | {1e3 * s['fenistein_van_hecke_R_c_surface']:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
