#!/usr/bin/python3
"""Digests of a refactor's outputs, for bench/neutrality.sh.

  /usr/bin/python3 bench/neutrality_digest.py NAME=DIR... > digests.json

For every HDF5 file under each DIR: the SHA-256 of every dataset's bytes (with its dtype
and shape) and the numeric root attributes except wall times. For every JSON file: its
leaf values by key path, without the keys that name the code, the date, paths or wall
times (and the stage book). What is left must not change in a neutral refactor.
"""
import glob
import hashlib
import json
import os
import sys

import h5py
import numpy as np

VOLATILE_KEYS = {"seconds", "wall_seconds", "solve_seconds", "wall_seconds_this_run", "wall_s", "date", "code",
                 "program", "source", "file", "particle_steps_per_second", "list_build_seconds", "resumed", "stages"}


def h5_digest(path):
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                data = np.ascontiguousarray(obj[()])
                out[name] = f"{data.dtype}{list(data.shape)}:" + hashlib.sha256(data.tobytes()).hexdigest()
        f.visititems(visit)
        for key, value in f.attrs.items():
            if isinstance(value, (int, float, np.integer, np.floating)) and "seconds" not in key:
                out["@" + key] = repr(float(value))
    return out


def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in VOLATILE_KEYS and not k.endswith("_seconds")
                and not k.endswith("_seconds_per_thread")}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x


def flatten(x, prefix, out):
    """Leaf values by key path (a.b[3].c), so that a difference names its entry."""
    if isinstance(x, dict):
        for k, v in x.items():
            flatten(v, f"{prefix}.{k}" if prefix else k, out)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            flatten(v, f"{prefix}[{i}]", out)
    else:
        out[prefix] = repr(x)


def json_digest(path):
    out = {}
    flatten(strip(json.load(open(path))), "", out)
    return out


def main():
    digests = {}
    for arg in sys.argv[1:]:
        name, root = arg.split("=", 1)
        for path in sorted(glob.glob(os.path.join(root, "**", "*"), recursive=True)):
            rel = f"{name}/{os.path.relpath(path, root)}"
            if path.endswith(".h5"):
                digests[rel] = h5_digest(path)
            elif path.endswith(".json") and not path.endswith("stages.json"):
                digests[rel] = json_digest(path)
    json.dump(digests, sys.stdout, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
