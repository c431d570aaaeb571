#!/usr/bin/python3
"""Read a shearband run directory from Python: fields, bands, laws, predictions, summary, with units.

    import shearband_io                          # scripts/ on sys.path; use /usr/bin/python3 (h5py)
    run = shearband_io.load_run("runs/split_bottom_quick")
    f = run.fields                               # DIR/fields.h5 (the DEM)
    f.r, f.z                                     # bin centres [m]
    f.fields["mu"], f.units["mu"], f.unit_source["mu"]      # array, "1", "attribute" | "table" | "unknown"
    f.band["R_c"], f.band.units["R_c"]           # /band (empty if the file has none)
    f.windows["time"], f.windows["anisotropy"]   # /windows (empty if none): n_windows, n_windows x n_z x n_r
    f.attrs["d_mean"], f.attr_units["d_mean"]    # root attributes, strings decoded
    run.predictions["mu_of_I"].band["W"]         # DIR/predictions/MODEL/prediction.h5
    run.predictions["mu_of_I"].coarser           # .../coarser/prediction.h5, or None
    run.laws["mu_of_I"].parameters, .units       # DIR/laws/MODEL.json; run.law: DIR/law.json (or None)
    run.summary["models"]                        # DIR/summary.json as a dict (or None)

Files (layout: DESIGN.md §6, averaging/README.md, continuum/README.md): `load_fields` reads a
fields.h5 or prediction.h5: /grid/r, /grid/z and the geometry attributes are required,
/fields/NAME must be n_z x n_r; /band (z, R_c, W and the optional R_c_stderr, W_stderr,
residual) and /windows (time and n_windows x n_z x n_r arrays) are optional, and an
optional dataset that is absent is absent from the dict (use .get). String attributes
are decoded whether fixed-length (bytes) or variable-length (str).

Units: a dataset's `units` attribute (SI, "1" for dimensionless) when it has one;
otherwise the tables below by dataset name (FIELD_UNITS, the prefixes in PREFIX_UNITS,
NAME_stderr as NAME, BAND_UNITS, GRID_UNITS, "s" for /windows/time) and "unknown" for a
name in none of them. `unit_source[name]` says which. Root attributes and law parameters
have no units attribute: ATTRIBUTE_UNITS and PARAMETER_UNITS give them.

Errors: a missing, unreadable or malformed file raises RunFileError (a ValueError) whose
message starts with the file name.
"""
import glob
import json
import os
from dataclasses import dataclass, field

import h5py
import numpy as np

# Units of the /fields datasets by name, for files written before datasets had a units attribute.
FIELD_UNITS = {
    "volume_fraction": "1", "density": "kg/m^3", "samples": "1", "coordination": "1",
    "omega": "1/s", "omega_over_Omega": "1", "d1": "1/s", "d2": "1/s", "strain_rate": "1/s",
    "theta": "rad", "pressure": "Pa", "shear_stress": "Pa", "deviator": "Pa", "anisotropy": "1",
    "mu": "1", "inertial_number": "1", "coaxiality": "1", "principal_misalignment": "deg",
    "neutral_misalignment": "deg", "fluidity": "1/s", "viscosity": "Pa s",
}
# Families of names: velocities, stress components and eigenvalues, unit eigenvectors, fabric.
PREFIX_UNITS = (("v_", "m/s"), ("sigma_", "Pa"), ("e_", "1"), ("fabric_", "1"))
BAND_UNITS = {"z": "m", "R_c": "m", "W": "m", "R_c_stderr": "m", "W_stderr": "m", "residual": "1"}
GRID_UNITS = {"r": "m", "z": "m"}
# Root attributes of fields.h5 and prediction.h5 (counts and flags are "1").
ATTRIBUTE_UNITS = {
    "R_i": "m", "R_s": "m", "R_o": "m", "H": "m", "d_mean": "m", "kernel_width": "m",
    "Omega": "1/s", "rho_p": "kg/m^3", "regularisation": "1/s",
    "averaging_start_time": "s", "averaging_end_time": "s", "window_interval": "s", "solve_seconds": "s",
    "samples": "1", "blocks": "1", "stress_sign_compression_positive": "1", "n_dofs": "1", "mpi_ranks": "1",
    "newton_iterations": "1", "picard_iterations": "1", "kinsol_iterations": "1", "continuation_steps": "1",
    "sequencing_levels": "1", "nonlocal_iterations": "1",
}
# Law parameters (DESIGN.md §6, law.json) and the evolution law's (law.json claims.5_evolution).
PARAMETER_UNITS = {
    "mu_max": "1", "mu_max_slope": "1/Pa", "mu_max_delta": "1", "p_0": "Pa", "gamma_dot_0": "1/s",
    "alpha": "1", "beta": "1", "mu_s": "1", "mu_2": "1", "I_0": "1", "b": "1", "A": "1",
    "mu_ref": "1", "gamma_dot_ref": "1/s", "n": "1", "d": "m", "rho_p": "kg/m^3",
    "a_ss": "1", "a_0": "1",
}
REQUIRED_ATTRIBUTES = ("R_i", "R_s", "R_o", "H", "Omega", "d_mean", "rho_p", "geometry", "coordinates")


class RunFileError(ValueError):
    """A file of a run directory is missing, unreadable or not in the shearband layout."""

    def __init__(self, path, what):
        super().__init__(f"{path}: {what}")
        self.path = path


class Datasets(dict):
    """The arrays of one HDF5 group by name, with .units[name] and .unit_source[name]."""

    def __init__(self):
        super().__init__()
        self.units = {}
        self.unit_source = {}


@dataclass
class Fields:
    """A fields.h5 (DEM) or prediction.h5 (continuum): same layout."""
    path: str
    grid: Datasets
    fields: Datasets
    band: Datasets
    windows: Datasets
    attrs: dict
    attr_units: dict

    @property
    def r(self):
        return self.grid["r"]

    @property
    def z(self):
        return self.grid["z"]

    @property
    def units(self):
        return self.fields.units

    @property
    def unit_source(self):
        return self.fields.unit_source


@dataclass
class Prediction(Fields):
    """DIR/predictions/MODEL/prediction.h5, with the same law on the mesh refined once less."""
    model: str = ""
    coarser: Fields | None = None


@dataclass
class Law:
    """A law.json: the model, its parameters with units, and the whole document."""
    path: str
    model: str
    parameters: dict
    uncertainty: dict
    units: dict
    fit: dict
    claims: dict
    document: dict


@dataclass
class Run:
    """Everything of a run directory that exists; absent optional files are None or empty."""
    directory: str
    fields: Fields
    summary: dict | None = None
    law: Law | None = None
    laws: dict = field(default_factory=dict)
    predictions: dict = field(default_factory=dict)


def decode(value):
    """An HDF5 attribute as a Python value: bytes and str both give str, numpy scalars plain numbers."""
    if isinstance(value, bytes):
        return value.decode("utf-8").rstrip("\x00")
    if isinstance(value, np.ndarray) and value.dtype.kind in "SO":
        return [decode(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def table_unit(group, name):
    """The unit a dataset of this name has in the shearband layout, or None."""
    if group == "grid":
        return GRID_UNITS.get(name)
    if group == "band":
        return BAND_UNITS.get(name)
    if group == "windows" and name == "time":
        return "s"
    if name.endswith("_stderr"):
        name = name[: -len("_stderr")]
    if name in FIELD_UNITS:
        return FIELD_UNITS[name]
    return next((unit for prefix, unit in PREFIX_UNITS if name.startswith(prefix)), None)


def read_group(f, path, group):
    """Every dataset of /group with its unit: the units attribute, else the table."""
    out = Datasets()
    if group not in f:
        return out
    if not isinstance(f[group], h5py.Group):
        raise RunFileError(path, f"/{group} is not a group")
    for name, ds in f[group].items():
        if not isinstance(ds, h5py.Dataset):
            continue
        out[name] = ds[()]
        unit = decode(ds.attrs["units"]) if "units" in ds.attrs else ""
        if isinstance(unit, str) and unit:
            out.units[name], out.unit_source[name] = unit, "attribute"
        elif table_unit(group, name) is not None:
            out.units[name], out.unit_source[name] = table_unit(group, name), "table"
        else:
            out.units[name], out.unit_source[name] = "unknown", "unknown"
    return out


def check_layout(path, grid, fields, band, windows, attrs):
    """The shapes and attributes the shearband readers require (DESIGN.md §6)."""
    for axis in ("r", "z"):
        if axis not in grid:
            raise RunFileError(path, f"/grid/{axis} missing")
        if grid[axis].ndim != 1 or grid[axis].size == 0:
            raise RunFileError(path, f"/grid/{axis} is not a non-empty 1-d array")
    missing = [a for a in REQUIRED_ATTRIBUTES if a not in attrs]
    if missing:
        raise RunFileError(path, "root attribute(s) " + ", ".join(missing) + " missing")
    shape = (grid["z"].size, grid["r"].size)
    for name, v in fields.items():
        if v.shape != shape:
            raise RunFileError(path, f"/fields/{name} is {v.shape}, not n_z x n_r = {shape}")
    if band:
        for name in ("z", "R_c", "W"):
            if name not in band:
                raise RunFileError(path, f"/band/{name} missing")
        for name, v in band.items():
            if v.shape != band["z"].shape:
                raise RunFileError(path, f"/band/{name} is not of /band/z's length")
    if windows:
        if "time" not in windows:
            raise RunFileError(path, "/windows/time missing")
        for name, v in windows.items():
            if name != "time" and v.shape != (windows["time"].size,) + shape:
                raise RunFileError(path, f"/windows/{name} is {v.shape}, not n_windows x n_z x n_r")


def read_h5(path):
    """The groups and root attributes of a fields.h5 layout file, checked."""
    if not os.path.isfile(path):
        raise RunFileError(path, "missing")
    try:
        with h5py.File(path, "r") as f:
            groups = {g: read_group(f, path, g) for g in ("grid", "fields", "band", "windows")}
            attrs = {k: decode(v) for k, v in f.attrs.items()}
    except OSError as e:  # not HDF5, truncated, or a checksum error in a dataset
        raise RunFileError(path, f"not a readable HDF5 file ({e})") from None
    check_layout(path, attrs=attrs, **groups)
    attr_units = {k: ATTRIBUTE_UNITS[k] for k in attrs if k in ATTRIBUTE_UNITS}
    return dict(path=path, attrs=attrs, attr_units=attr_units, **groups)


def load_fields(path):
    """A fields.h5 or prediction.h5 as Fields."""
    return Fields(**read_h5(path))


def load_prediction(path, model=""):
    """A prediction.h5 and, if present, coarser/prediction.h5 beside it."""
    coarser = os.path.join(os.path.dirname(path), "coarser", "prediction.h5")
    return Prediction(**read_h5(path), model=model,
                      coarser=load_fields(coarser) if os.path.exists(coarser) else None)


def load_json(path):
    """A JSON file as a dict."""
    if not os.path.isfile(path):
        raise RunFileError(path, "missing")
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, UnicodeDecodeError) as e:
        raise RunFileError(path, f"unreadable ({e})") from None
    except json.JSONDecodeError as e:
        raise RunFileError(path, f"not valid JSON ({e})") from None


def load_law(path):
    """A law.json as Law."""
    doc = load_json(path)
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters", {}), dict):
        raise RunFileError(path, "not a law.json (an object with model and parameters)")
    parameters = doc.get("parameters", {})
    return Law(path=path, model=doc.get("model", ""), parameters=parameters,
               uncertainty=doc.get("uncertainty", {}),
               units={k: PARAMETER_UNITS.get(k, "unknown") for k in parameters if not isinstance(parameters[k], str)},
               fit=doc.get("fit", {}), claims=doc.get("claims", {}), document=doc)


def load_run(directory):
    """DIR/fields.h5 (required), summary.json, law.json, laws/*.json, predictions/*/prediction.h5."""
    if not os.path.isdir(directory):
        raise RunFileError(directory, "not a directory")
    run = Run(directory=directory, fields=load_fields(os.path.join(directory, "fields.h5")))
    summary = os.path.join(directory, "summary.json")
    if os.path.exists(summary):
        run.summary = load_json(summary)
    law = os.path.join(directory, "law.json")
    if os.path.exists(law):
        run.law = load_law(law)
    for path in sorted(glob.glob(os.path.join(directory, "laws", "*.json"))):
        run.laws[os.path.splitext(os.path.basename(path))[0]] = load_law(path)
    # A model directory without prediction.h5 is a predict stage that did not finish.
    for path in sorted(glob.glob(os.path.join(directory, "predictions", "*", "prediction.h5"))):
        model = os.path.basename(os.path.dirname(path))
        run.predictions[model] = load_prediction(path, model)
    return run
