"""The speed-against-error table of bench/run_continuum_bench.sh: every run's prediction.h5
against the reference (the finest) one, bin by bin on the averaging grid."""
import sys, os
import h5py
import numpy as np

out = sys.argv[1]
times = dict(line.split() for line in open(os.path.join(out, "times.txt")))

def load(name):
    with h5py.File(os.path.join(out, name, "prediction.h5"), "r") as f:
        return {"omega": f["/fields/omega_over_Omega"][...], "R_c": f["/band/R_c"][...], "W": f["/band/W"][...],
                "z": f["/band/z"][...], "n_dofs": f.attrs["n_dofs"], "solve": f.attrs["solve_seconds"],
                "newton": f.attrs["newton_iterations"], "H": f.attrs["H"]}

ref = load("reference")
# heights with a band in the reference, away from the bottom bin (the slit) and the top bin
ok = np.isfinite(ref["R_c"]) & (ref["z"] > ref["z"][0]) & (ref["z"] < ref["H"])
print("| run | dofs | Newton | solve [s] | process [s] | max dR_c/R_c | max dW/W | max d(omega/Omega) |")
print("|---|---|---|---|---|---|---|---|")
for name in times:
    r = load(name)
    dR = np.nanmax(np.abs(r["R_c"][ok] - ref["R_c"][ok]) / ref["R_c"][ok])
    dW = np.nanmax(np.abs(r["W"][ok] - ref["W"][ok]) / ref["W"][ok])
    dw = np.nanmax(np.abs(r["omega"] - ref["omega"]))
    print(f"| {name} | {int(r['n_dofs'])} | {int(r['newton'])} | {r['solve']:.3g} | {float(times[name]):.3g} | "
          f"{dR:.2%} | {dW:.2%} | {dw:.2e} |")
