// fields.h5 from the rest of the ecosystem: a file written with h5py
// (variable-length str attributes, fixed-length np.bytes_ ones, no optional
// /band datasets) is read as written, ours are read by h5py as str, and a grid
// that is not finite and increasing is refused. Checksums: a damaged file is
// refused or read identically, never misread.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

#include "common/errors.h"
#include "common/fields_file.h"
#include "common/hdf5_file.h"

using namespace shearband;
namespace fs = std::filesystem;

#ifndef SHEARBAND_TEST_TMP
#  error "tests/CMakeLists.txt must define SHEARBAND_TEST_TMP"
#endif

namespace
{

  // Runs Debian's python3 (which has h5py) on SCRIPT; returns its exit status.
  int
  python(const std::string &script)
  {
    const fs::path file = fs::path(SHEARBAND_TEST_TMP) / "fields_file_test.py";
    std::ofstream(file) << script;
    const int raw =
      std::system(("/usr/bin/python3 '" + file.string() + "'").c_str());
    return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  }

} // namespace

TEST_CASE("fields.h5 written by h5py is read as written", "[fields][interop]")
{
  const std::string path =
    (fs::path(SHEARBAND_TEST_TMP) / "h5py_fields.h5").string();
  REQUIRE(
    python(
      "import h5py, numpy as np\n"
      "f = h5py.File('" +
      path +
      "', 'w')\n"
      "f['grid/r'] = np.linspace(0.02, 0.10, 5)\n"
      "f['grid/z'] = np.linspace(0.002, 0.030, 4)\n"
      "f['fields/omega_over_Omega'] = np.tile(np.linspace(0, 1, 5), (4, 1))\n"
      "f['band/z'] = np.linspace(0.002, 0.030, 4)\n"
      "f['band/R_c'] = np.full(4, 0.06)\n"
      "f['band/W'] = np.full(4, 0.01)\n"
      "for k, v in dict(R_i=0.0147, R_s=0.085, R_o=0.11, H=0.036, Omega=0.1257, d_mean=0.0022,\n"
      "                 rho_p=2000.0).items():\n"
      "    f.attrs[k] = v\n"
      "f.attrs['geometry'] = 'split_bottom'\n"      // h5py's default:
                                                    // variable-length str
      "f.attrs['coordinates'] = np.bytes_(b'rz')\n" // fixed length, NULLPAD
      "f.close()\n") == 0);
  const FieldsData d = read_fields(path);
  CHECK(d.geometry == "split_bottom");
  CHECK(d.coordinates ==
        "rz"); // not "r": the fixed-length string keeps its last character
  CHECK(d.source.empty());
  CHECK(d.scene.empty());
  CHECK(d.R_s == 0.085);
  REQUIRE(d.band_z.size() == 4);
  CHECK(d.band_R_c[2] == 0.06);
  CHECK(std::isnan(
    d.band_R_c_stderr[0])); // the optional datasets are NaN, not an error
  CHECK(std::isnan(d.band_residual[3]));
  CHECK(d.fields.at("omega_over_Omega")[4] == 1.0);

  SECTION("our files give h5py str attributes, not bytes")
  {
    FieldsData ours = d;
    ours.source     = "shearband test";
    const std::string out =
      (fs::path(SHEARBAND_TEST_TMP) / "our_fields.h5").string();
    write_fields(out, ours);
    CHECK(
      python(
        "import h5py, sys\n"
        "a = h5py.File('" +
        out +
        "', 'r').attrs\n"
        "ok = all(isinstance(a[k], str) for k in ('geometry', 'coordinates', 'source'))\n"
        "sys.exit(0 if ok and a['coordinates'] == 'rz' and a['source'] == 'shearband test' else 1)\n") ==
      0);
    CHECK(read_fields(out).coordinates == "rz");
  }
  SECTION("a grid that is not finite and increasing is refused")
  {
    REQUIRE(python("import h5py, numpy as np\n"
                   "f = h5py.File('" +
                   path +
                   "', 'r+')\n"
                   "f['grid/r'][2] = np.nan\n"
                   "f.close()\n") == 0);
    CHECK_THROWS_WITH(read_fields(path),
                      Catch::Contains("/grid/r is not finite and increasing"));
  }
  fs::remove(path);
}

namespace
{

  bool
  same(const FieldsData &a, const FieldsData &b)
  {
    auto eq = [](const std::vector<double> &x, const std::vector<double> &y) {
      if (x.size() != y.size())
        return false;
      for (std::size_t k = 0; k < x.size(); ++k)
        if (!(x[k] == y[k] || (std::isnan(x[k]) && std::isnan(y[k]))))
          return false;
      return true;
    };
    if (!eq(a.r, b.r) || !eq(a.z, b.z) || !eq(a.band_R_c, b.band_R_c) ||
        !eq(a.band_W, b.band_W))
      return false;
    if (a.fields.size() != b.fields.size() || a.numbers != b.numbers)
      return false;
    for (const auto &[k, v] : a.fields)
      if (!b.fields.count(k) || !eq(v, b.fields.at(k)))
        return false;
    return a.geometry == b.geometry && a.scene == b.scene && a.code == b.code &&
           a.R_s == b.R_s && a.H == b.H;
  }

  FieldsData
  sample_fields()
  {
    FieldsData d;
    for (int i = 0; i < 60; ++i)
      d.r.push_back(0.015 + 0.0016 * i);
    for (int k = 0; k < 40; ++k)
      d.z.push_back(0.0014 + 0.0009 * k);
    d.R_i = 0.0147, d.R_s = 0.085, d.R_o = 0.11, d.H = 0.036, d.Omega = 0.1257,
    d.d_mean = 0.0022, d.rho_p = 2000;
    d.geometry = "split_bottom", d.coordinates = "rz", d.source = "test",
    d.scene = "subsection dem\nend\n";
    for (const char *name : {"omega_over_Omega", "pressure", "volume_fraction"})
      {
        auto &f = d.add(name);
        for (std::size_t q = 0; q < f.size(); ++q)
          f[q] = 0.25 + 1e-3 * double(q) + (name[0] == 'p' ? 1.0 : 0.0);
      }
    d.numbers["samples"] = 600;
    d.fit_bands();
    return d;
  }

} // namespace

TEST_CASE("every dataset of fields.h5 carries its SI unit", "[fields]")
{
  const std::string out =
    (fs::path(SHEARBAND_TEST_TMP) / "units_fields.h5").string();
  FieldsData d = sample_fields();
  d.add("sigma_rz");
  d.add("v_phi_stderr");
  d.window_time = {0.5, 1.5};
  d.windows["mu"].assign(2 * d.z.size() * d.r.size(), 0.3);
  write_fields(out, d);
  const Hdf5File f(out, Hdf5File::Mode::read);
  CHECK(f.read_attribute_string_on("/grid/r", "units") == "m");
  CHECK(f.read_attribute_string_on("/fields/pressure", "units") == "Pa");
  CHECK(f.read_attribute_string_on("/fields/omega_over_Omega", "units") == "1");
  CHECK(f.read_attribute_string_on("/fields/volume_fraction", "units") == "1");
  CHECK(f.read_attribute_string_on("/fields/sigma_rz", "units") == "Pa");
  CHECK(f.read_attribute_string_on("/fields/v_phi_stderr", "units") == "m/s");
  CHECK(f.read_attribute_string_on("/band/W", "units") == "m");
  CHECK(f.read_attribute_string_on("/band/residual", "units") == "1");
  CHECK(f.read_attribute_string_on("/windows/time", "units") == "s");
  CHECK(f.read_attribute_string_on("/windows/mu", "units") == "1");
  // h5py sees them as str.
  CHECK(
    python(
      "import h5py, sys\n"
      "f = h5py.File('" +
      out +
      "', 'r')\n"
      "sys.exit(0 if f['fields/pressure'].attrs['units'] == 'Pa' and f['band/R_c'].attrs['units'] == 'm' else 1)\n") ==
    0);
  // A field without a declared unit is refused before anything is written.
  d.add("made_up_field");
  const std::string refused =
    (fs::path(SHEARBAND_TEST_TMP) / "units_refused.h5").string();
  fs::remove(refused);
  CHECK_THROWS_WITH(write_fields(refused, d),
                    Catch::Contains("made_up_field") &&
                      Catch::Contains("no declared unit"));
  CHECK(!fs::exists(refused));
  CHECK(!fs::exists(refused + ".tmp"));
  fs::remove(out);
}

TEST_CASE("an XDMF file beside fields.h5 describes every field for ParaView",
          "[fields]")
{
  const fs::path dir = fs::path(SHEARBAND_TEST_TMP) / "xdmf";
  fs::create_directories(dir);
  const FieldsData d = sample_fields();
  write_fields((dir / "fields.h5").string(), d);
  REQUIRE(fs::exists(dir / "fields.xmf"));
  // Every DataItem names a dataset of the file with the stated dimensions;
  // every field is an attribute on the (z, r) rectilinear mesh.
  CHECK(
    python(
      "import h5py, os, sys, xml.etree.ElementTree as ET\n"
      "xmf = '" +
      (dir / "fields.xmf").string() +
      "'\n"
      "grid = ET.parse(xmf).getroot().find('Domain/Grid')\n"
      "topo = grid.find('Topology')\n"
      "ok = topo.get('TopologyType') == '2DRectMesh' and topo.get('Dimensions') == '40 60'\n"
      "names = set()\n"
      "for item in grid.iter('DataItem'):\n"
      "    file, path = item.text.split(':')\n"
      "    with h5py.File(os.path.join(os.path.dirname(xmf), file), 'r') as f:\n"
      "        ok = ok and tuple(int(n) for n in item.get('Dimensions').split()) == f[path].shape\n"
      "for a in grid.iter('Attribute'):\n"
      "    names.add(a.get('Name'))\n"
      "ok = ok and names == {'omega_over_Omega', 'pressure', 'volume_fraction'}\n"
      "sys.exit(0 if ok else 1)\n") == 0);
  fs::remove_all(dir);
}

TEST_CASE(
  "fields.h5 carries checksums: a damaged file is refused, never misread",
  "[fields]")
{
  const FieldsData  written = sample_fields();
  const std::string path =
    (fs::path(SHEARBAND_TEST_TMP) / "checksummed.h5").string();
  write_fields(path, written);
  const FieldsData clean =
    read_fields(path); // what the undamaged file reads as
  REQUIRE(clean.fields.at("pressure") == written.fields.at("pressure"));
  REQUIRE(!clean.code.empty());
  std::string bytes;
  {
    std::ifstream in(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  SECTION("one flipped bit in a dataset's data fails its Fletcher-32 checksum")
  {
    // The pressure field's first value (1.25) as it is stored, little-endian.
    const double      first = clean.fields.at("pressure")[0];
    const std::string pattern(reinterpret_cast<const char *>(&first),
                              sizeof first);
    const auto        at = bytes.find(pattern);
    REQUIRE(at != std::string::npos);
    std::string damaged = bytes;
    damaged[at + 3]     = char(damaged[at + 3] ^ 0x10);
    std::ofstream(path, std::ios::binary) << damaged;
    CHECK_THROWS_WITH(read_fields(path), Catch::Contains("checksum"));
  }
  SECTION(
    "4 KB overwritten at random places: exit 2 or the clean file's data, never a crash, a hang or a "
    "silent difference")
  {
    std::mt19937 rng(2026);
    int          refused = 0, identical = 0;
    for (int trial = 0; trial < 20; ++trial)
      {
        std::string       damaged = bytes;
        const std::size_t at =
          std::uniform_int_distribution<std::size_t>(0, bytes.size() - 1)(rng);
        for (std::size_t k = at; k < std::min(bytes.size(), at + 4096); ++k)
          damaged[k] = char(rng());
        std::ofstream(path, std::ios::binary) << damaged;
        const pid_t child = fork();
        REQUIRE(child >= 0);
        if (child == 0)
          {
            alarm(30); // a hang ends as a signal, which the parent counts as a
                       // failure
            int code = 3;
            try
              {
                code = same(read_fields(path), clean) ? 0 : 1;
              }
            catch (const InputError &)
              {
                code = 2;
              }
            catch (...)
              {
                code = 4;
              }
            std::_Exit(code);
          }
        int status = 0;
        waitpid(child, &status, 0);
        INFO("trial " << trial << " at byte " << at << " of " << bytes.size());
        REQUIRE(WIFEXITED(status));
        const int code = WEXITSTATUS(status);
        CHECK((code == 0 || code == 2));
        refused += code == 2, identical += code == 0;
      }
    CHECK(refused + identical == 20);
    CHECK(refused > 0);
  }
  fs::remove(path);
}
