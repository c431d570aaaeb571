// fields.h5 from the rest of the ecosystem: a file written with h5py (variable-length str
// attributes, fixed-length np.bytes_ ones, no optional /band datasets) is read as written,
// ours are read by h5py as str, and a grid that is not finite and increasing is refused.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/errors.h"
#include "common/fields_file.h"

using namespace shearband;
namespace fs = std::filesystem;

#ifndef SHEARBAND_TEST_TMP
#error "tests/CMakeLists.txt must define SHEARBAND_TEST_TMP"
#endif

namespace {

// Runs Debian's python3 (which has h5py) on SCRIPT; returns its exit status.
int python(const std::string& script) {
  const fs::path file = fs::path(SHEARBAND_TEST_TMP) / "fields_file_test.py";
  std::ofstream(file) << script;
  const int raw = std::system(("/usr/bin/python3 '" + file.string() + "'").c_str());
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

}  // namespace

TEST_CASE("fields.h5 written by h5py is read as written", "[fields][interop]") {
  const std::string path = (fs::path(SHEARBAND_TEST_TMP) / "h5py_fields.h5").string();
  REQUIRE(python("import h5py, numpy as np\n"
                 "f = h5py.File('" + path + "', 'w')\n"
                 "f['grid/r'] = np.linspace(0.02, 0.10, 5)\n"
                 "f['grid/z'] = np.linspace(0.002, 0.030, 4)\n"
                 "f['fields/omega_over_Omega'] = np.tile(np.linspace(0, 1, 5), (4, 1))\n"
                 "f['band/z'] = np.linspace(0.002, 0.030, 4)\n"
                 "f['band/R_c'] = np.full(4, 0.06)\n"
                 "f['band/W'] = np.full(4, 0.01)\n"
                 "for k, v in dict(R_i=0.0147, R_s=0.085, R_o=0.11, H=0.036, Omega=0.1257, d_mean=0.0022,\n"
                 "                 rho_p=2000.0).items():\n"
                 "    f.attrs[k] = v\n"
                 "f.attrs['geometry'] = 'split_bottom'\n"        // h5py's default: variable-length str
                 "f.attrs['coordinates'] = np.bytes_(b'rz')\n"  // fixed length, NULLPAD
                 "f.close()\n") == 0);
  const FieldsData d = read_fields(path);
  CHECK(d.geometry == "split_bottom");
  CHECK(d.coordinates == "rz");  // not "r": the fixed-length string keeps its last character
  CHECK(d.source.empty());
  CHECK(d.scene.empty());
  CHECK(d.R_s == 0.085);
  REQUIRE(d.band_z.size() == 4);
  CHECK(d.band_R_c[2] == 0.06);
  CHECK(std::isnan(d.band_R_c_stderr[0]));  // the optional datasets are NaN, not an error
  CHECK(std::isnan(d.band_residual[3]));
  CHECK(d.fields.at("omega_over_Omega")[4] == 1.0);

  SECTION("our files give h5py str attributes, not bytes") {
    FieldsData ours = d;
    ours.source = "shearband test";
    const std::string out = (fs::path(SHEARBAND_TEST_TMP) / "our_fields.h5").string();
    write_fields(out, ours);
    CHECK(python("import h5py, sys\n"
                 "a = h5py.File('" + out + "', 'r').attrs\n"
                 "ok = all(isinstance(a[k], str) for k in ('geometry', 'coordinates', 'source'))\n"
                 "sys.exit(0 if ok and a['coordinates'] == 'rz' and a['source'] == 'shearband test' else 1)\n") == 0);
    CHECK(read_fields(out).coordinates == "rz");
  }
  SECTION("a grid that is not finite and increasing is refused") {
    REQUIRE(python("import h5py, numpy as np\n"
                   "f = h5py.File('" + path + "', 'r+')\n"
                   "f['grid/r'][2] = np.nan\n"
                   "f.close()\n") == 0);
    CHECK_THROWS_WITH(read_fields(path), Catch::Contains("/grid/r is not finite and increasing"));
  }
  fs::remove(path);
}
