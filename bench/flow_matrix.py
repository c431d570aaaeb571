#!/usr/bin/python3
"""The validation matrix of the flow calibration: the band of each prediction against its DEM
fields, rms over the heights 0.2 H <= z <= H - 2 d (the issue #16 targets), and the omega/Omega
rms over the bins of the calibration's selection rule (2 d from the walls and below the surface).

  /usr/bin/python3 bench/flow_matrix.py SCENE_DIR:FIELDS.h5 LAW_NAME:PREDICTION.h5 ...
Each argument after the first pair names a scene (SCENE=FIELDS) or a prediction of it
(SCENE/LAW=PREDICTION). Prints one markdown row per prediction."""
import sys
import h5py
import numpy as np


def band_errors(fields, prediction):
    f, p = h5py.File(fields, "r"), h5py.File(prediction, "r")
    d, H = float(f.attrs["d_mean"]), float(f.attrs["H"])
    rows = []
    for z, rc, w, rcp, wp in zip(f["band/z"][:], f["band/R_c"][:], f["band/W"][:], p["band/R_c"][:], p["band/W"][:]):
        if 0.2 * H <= z <= H - 2 * d and np.isfinite(rc) and np.isfinite(rcp) and w > 0:
            rows.append(((rcp - rc) / d, (wp - w) / w))
    a = np.array(rows)
    wf, wp = f["fields/omega_over_Omega"][:], p["fields/omega_over_Omega"][:]
    r, zz = f["grid/r"][:], f["grid/z"][:]
    R_i, R_o = float(f.attrs["R_i"]), float(f.attrs["R_o"])
    mask = np.zeros_like(wf, dtype=bool)
    for iz, z in enumerate(zz):
        for ir, x in enumerate(r):
            mask[iz, ir] = x > R_i + 2 * d and x < R_o - 2 * d and 2 * d < z < H - 2 * d
    mask &= np.isfinite(wf) & np.isfinite(wp)
    omega_rms = float(np.sqrt(np.mean((wf[mask] - wp[mask]) ** 2)))
    W_stderr = f["band/W_stderr"][:] / f["band/W"][:] if "band/W_stderr" in f else np.array([np.nan])
    return (float(np.sqrt(np.mean(a[:, 0] ** 2))), float(np.sqrt(np.mean(a[:, 1] ** 2))), omega_rms, len(a),
            float(np.nanmedian(W_stderr)))


def main(argv):
    scenes = {}
    print("| scene | law | R_c rms [d] | W rms [%] | omega/Omega rms | heights | DEM W stderr (median) [%] |")
    print("|---|---|---|---|---|---|---|")
    for arg in argv:
        key, path = arg.split("=", 1)
        if "/" not in key:
            scenes[key] = path
            continue
        scene, law = key.split("/", 1)
        rc, w, om, n, se = band_errors(scenes[scene], path)
        print(f"| {scene} | {law} | {rc:.2f} | {100 * w:.1f} | {om:.3f} | {n} | {100 * se:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
