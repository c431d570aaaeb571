#!/usr/bin/python3
"""Tests of scripts/shearband_io.py on small synthetic files in the layout the C++ writes.

  /usr/bin/python3 scripts/test_shearband_io.py      (CTest: python_shearband_io)

The files are written with h5py: /grid, /fields, /band, /windows and the root attributes
as common/fields_file.cc writes them, in the two string kinds (fixed-length NULLTERM bytes
as older builds wrote, variable-length str as newer ones do), with and without the datasets'
`units` attribute.
"""
import json
import os
import sys
import tempfile
import unittest

import h5py
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import shearband_io  # noqa: E402

NR, NZ, NW = 5, 3, 4
R = 0.01 + 0.002 * np.arange(NR)
Z = 0.001 + 0.002 * np.arange(NZ)
GEOMETRY = {"R_i": 0.009, "R_s": 0.014, "R_o": 0.02, "H": 0.006, "Omega": 0.5, "d_mean": 0.001, "rho_p": 2500.0}


def field(k):
    """A known n_z x n_r array, different for every k."""
    return np.arange(NZ * NR, dtype=float).reshape(NZ, NR) + 100 * k


def fixed_string(obj, name, text):
    """A fixed-length NULLTERM UTF-8 string attribute, as the older C++ wrote them."""
    data = text.encode() + b"\0"
    tid = h5py.h5t.C_S1.copy()
    tid.set_size(len(data))
    tid.set_strpad(h5py.h5t.STR_NULLTERM)
    tid.set_cset(h5py.h5t.CSET_UTF8)
    space = h5py.h5s.create(h5py.h5s.SCALAR)
    attr = h5py.h5a.create(obj.id, name.encode(), tid, space)
    attr.write(np.array(data, dtype=f"S{len(data)}"), mtype=tid)


def write_file(path, fields, old_style, band=True, band_optional=True, windows=True, units=None, extra_attrs=None):
    """A fields.h5/prediction.h5; units: dataset path -> unit written as its attribute (new style)."""
    units = units or {}
    with h5py.File(path, "w") as f:
        f["grid/r"], f["grid/z"] = R, Z
        for k, name in enumerate(fields):
            f["fields/" + name] = field(k)
        if band:
            f["band/z"] = Z
            f["band/R_c"] = np.array([0.015, 0.014, np.nan])
            f["band/W"] = np.array([0.001, 0.002, np.nan])
            if band_optional:
                f["band/R_c_stderr"] = np.array([1e-4, 2e-4, np.nan])
                f["band/W_stderr"] = np.array([3e-4, 4e-4, np.nan])
                f["band/residual"] = np.array([0.01, 0.02, np.nan])
        if windows:
            f["windows/time"] = 0.1 * np.arange(1, NW + 1)
            f["windows/anisotropy"] = np.ones((NW, NZ, NR)) * 0.2
        for name, unit in units.items():
            if isinstance(unit, bytes):
                fixed_string(f[name], "units", unit.decode())
            else:
                f[name].attrs["units"] = unit
        for k, v in GEOMETRY.items():
            f.attrs[k] = v
        for k, v in (extra_attrs or {}).items():
            f.attrs[k] = v
        for k, v in (("geometry", "split_bottom"), ("coordinates", "rz"), ("source", "test_shearband_io.py")):
            if old_style:
                fixed_string(f, k, v)
            else:
                f.attrs[k] = v  # h5py: variable-length UTF-8


class Files(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = self.tmp.name

    def tearDown(self):
        self.tmp.cleanup()

    def path(self, *parts):
        p = os.path.join(self.dir, *parts)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        return p


class FieldsFile(Files):
    def test_old_file_values_and_units_from_the_table(self):
        names = ["omega_over_Omega", "pressure", "pressure_stderr", "density", "v_phi", "sigma_rz", "e_max_r",
                 "fabric_rr", "strain_rate", "theta", "made_up_field"]
        p = self.path("fields.h5")
        write_file(p, names, old_style=True, extra_attrs={"samples": 600.0, "window_interval": 0.1})
        f = shearband_io.load_fields(p)
        np.testing.assert_array_equal(f.r, R)
        np.testing.assert_array_equal(f.z, Z)
        for k, name in enumerate(names):
            np.testing.assert_array_equal(f.fields[name], field(k))
        expected = {"omega_over_Omega": "1", "pressure": "Pa", "pressure_stderr": "Pa", "density": "kg/m^3",
                    "v_phi": "m/s", "sigma_rz": "Pa", "e_max_r": "1", "fabric_rr": "1", "strain_rate": "1/s",
                    "theta": "rad"}
        for name, unit in expected.items():
            self.assertEqual(f.units[name], unit, name)
            self.assertEqual(f.unit_source[name], "table", name)
        self.assertEqual((f.units["made_up_field"], f.unit_source["made_up_field"]), ("unknown", "unknown"))
        self.assertEqual(f.grid.units, {"r": "m", "z": "m"})
        self.assertEqual(f.band.units["R_c"], "m")
        self.assertEqual(f.band.units["residual"], "1")
        self.assertEqual(f.windows.units["time"], "s")
        self.assertEqual(f.windows.units["anisotropy"], "1")
        self.assertEqual(f.attr_units["d_mean"], "m")
        self.assertEqual(f.attr_units["window_interval"], "s")
        # Fixed-length strings come back as str, without the terminator.
        self.assertEqual(f.attrs["geometry"], "split_bottom")
        self.assertEqual(f.attrs["coordinates"], "rz")
        self.assertIsInstance(f.attrs["source"], str)
        self.assertEqual(f.attrs["d_mean"], 0.001)
        self.assertIsInstance(f.attrs["samples"], float)

    def test_new_file_units_from_the_attribute(self):
        names = ["pressure", "mu", "custom"]
        p = self.path("fields.h5")
        write_file(p, names, old_style=False,
                   units={"fields/pressure": "Pa", "fields/mu": b"1", "fields/custom": "N/m", "band/W": "m",
                          "grid/r": "m", "windows/time": "s"})
        f = shearband_io.load_fields(p)
        self.assertEqual(f.attrs["geometry"], "split_bottom")  # variable-length str
        self.assertEqual(f.attrs["coordinates"], "rz")
        for name, unit in (("pressure", "Pa"), ("mu", "1"), ("custom", "N/m")):  # str, fixed-length bytes, str
            self.assertEqual((f.units[name], f.unit_source[name]), (unit, "attribute"), name)
        self.assertEqual((f.band.units["W"], f.band.unit_source["W"]), ("m", "attribute"))
        self.assertEqual((f.band.units["R_c"], f.band.unit_source["R_c"]), ("m", "table"))
        self.assertEqual(f.grid.unit_source, {"r": "attribute", "z": "table"})
        self.assertEqual(f.windows.unit_source["time"], "attribute")
        np.testing.assert_array_equal(f.band["R_c"], [0.015, 0.014, np.nan])

    def test_optional_datasets_may_be_absent(self):
        p = self.path("prediction.h5")
        write_file(p, ["omega_over_Omega"], old_style=False, band_optional=False, windows=False)
        f = shearband_io.load_fields(p)
        self.assertEqual(sorted(f.band), ["R_c", "W", "z"])
        self.assertNotIn("R_c_stderr", f.band)
        self.assertIsNone(f.band.get("residual"))
        self.assertEqual(len(f.windows), 0)
        write_file(p, ["omega_over_Omega"], old_style=True, band=False, windows=False)
        f = shearband_io.load_fields(p)
        self.assertEqual(len(f.band), 0)
        self.assertEqual(len(f.windows), 0)


class Errors(Files):
    def assert_error(self, path, words):
        with self.assertRaises(shearband_io.RunFileError) as e:
            shearband_io.load_fields(path)
        self.assertTrue(str(e.exception).startswith(path), str(e.exception))
        self.assertIn(words, str(e.exception))

    def test_missing_and_garbled_files(self):
        self.assert_error(self.path("none.h5"), "missing")
        p = self.path("garbled.h5")
        with open(p, "wb") as fh:
            fh.write(b"not hdf5 at all" * 10)
        self.assert_error(p, "not a readable HDF5 file")
        j = self.path("bad.json")
        with open(j, "w") as fh:
            fh.write("{\"model\": ")
        with self.assertRaises(shearband_io.RunFileError) as e:
            shearband_io.load_law(j)
        self.assertTrue(str(e.exception).startswith(j))

    def test_wrong_layout(self):
        p = self.path("fields.h5")
        write_file(p, ["mu"], old_style=False)
        with h5py.File(p, "a") as f:
            f["fields/wrong"] = np.zeros((NR, NZ))
        self.assert_error(p, "/fields/wrong")
        write_file(p, ["mu"], old_style=False)
        with h5py.File(p, "a") as f:
            del f.attrs["d_mean"]
        self.assert_error(p, "d_mean")
        write_file(p, ["mu"], old_style=False)
        with h5py.File(p, "a") as f:
            del f["grid/z"]
        self.assert_error(p, "/grid/z")


class RunDirectory(Files):
    def test_load_run(self):
        write_file(self.path("fields.h5"), ["omega_over_Omega", "pressure"], old_style=True)
        write_file(self.path("predictions", "mu_of_I", "prediction.h5"), ["omega_over_Omega", "viscosity"],
                   old_style=False, windows=False)
        write_file(self.path("predictions", "mu_of_I", "coarser", "prediction.h5"), ["omega_over_Omega"],
                   old_style=False, windows=False)
        write_file(self.path("predictions", "power_law", "prediction.h5"), ["omega_over_Omega"], old_style=False,
                   windows=False, band_optional=False)
        os.makedirs(self.path("predictions", "failed", "x"))  # a predict stage that wrote nothing
        law = {"model": "mu_of_I", "parameters": {"mu_s": 0.1, "mu_2": 0.5, "I_0": 0.3, "d": 0.001, "rho_p": 2500},
               "uncertainty": {"mu_s": {"ci95": [0.09, 0.11]}}, "fit": {"rmse": 0.01}, "claims": {"6_sigma_rz": {}}}
        for p in (self.path("law.json"), self.path("laws", "mu_of_I.json")):
            with open(p, "w") as fh:
                json.dump(law, fh)
        with open(self.path("summary.json"), "w") as fh:
            json.dump({"scene": {"name": "test"}}, fh)
        run = shearband_io.load_run(self.dir)
        np.testing.assert_array_equal(run.fields.fields["pressure"], field(1))
        self.assertEqual(run.summary["scene"]["name"], "test")
        self.assertEqual(sorted(run.predictions), ["mu_of_I", "power_law"])
        mu_of_i = run.predictions["mu_of_I"]
        self.assertEqual(mu_of_i.model, "mu_of_I")
        self.assertEqual(mu_of_i.units["viscosity"], "Pa s")
        np.testing.assert_array_equal(mu_of_i.fields["viscosity"], field(1))
        self.assertIsNotNone(mu_of_i.coarser)
        np.testing.assert_array_equal(mu_of_i.coarser.band["W"], [0.001, 0.002, np.nan])
        self.assertIsNone(run.predictions["power_law"].coarser)
        self.assertEqual(run.law.model, "mu_of_I")
        self.assertEqual(run.law.parameters["I_0"], 0.3)
        self.assertEqual(run.law.units, {"mu_s": "1", "mu_2": "1", "I_0": "1", "d": "m", "rho_p": "kg/m^3"})
        self.assertEqual(run.law.uncertainty["mu_s"]["ci95"], [0.09, 0.11])
        self.assertEqual(list(run.laws), ["mu_of_I"])

    def test_a_run_without_fields_is_refused(self):
        with self.assertRaises(shearband_io.RunFileError) as e:
            shearband_io.load_run(self.dir)
        self.assertIn("fields.h5", str(e.exception))


if __name__ == "__main__":
    unittest.main()
