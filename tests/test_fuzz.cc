// A fuzz pass over every kind of file shearband reads: random truncations and
// overwrites of a clean file, each run through the real program (a child
// process under a timeout). Every one must end with exit 0 or exit 2 (one line
// naming the file), never a crash, a hang or exit 1. The HDF5 files carry
// checksums, so a corrupted checkpoint must be refused or resume to exactly the
// clean file's state. A text file (scene, law, dump, mesh) may be corrupted
// into another valid file, which no reader can tell: for those the pass asks
// for a clean exit only. fields.h5 is fuzzed in tests/test_fields_file.cc.
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "common/hdf5_file.h"
#include "continuum_fixtures.h"

#ifndef SHEARBAND_BINARY
#  error "tests/CMakeLists.txt must define SHEARBAND_BINARY"
#endif

namespace fs = std::filesystem;
using namespace shearband;

namespace
{

  fs::path
  scratch(const std::string &name)
  {
    const fs::path d = fs::path(SHEARBAND_TEST_TMP) / ("fuzz_" + name);
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
  }

  std::string
  quote(const std::string &s)
  {
    std::string q = "'";
    for (char c : s)
      q += (c == '\'') ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  }

  std::string
  slurp(const fs::path &p)
  {
    std::ifstream     in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  // The corruption k of a file: even k truncate it at a random length, odd k
  // overwrite 4 KB (or a quarter of a small file) at a random offset with
  // random bytes.
  void
  corrupt(const fs::path &clean, const fs::path &out, unsigned k)
  {
    std::string  bytes = slurp(clean);
    std::mt19937 rng(1000 + k);
    if (k % 2 == 0)
      {
        bytes.resize(
          std::uniform_int_distribution<std::size_t>(0, bytes.size() - 1)(rng));
      }
    else
      {
        const std::size_t n =
          std::min<std::size_t>(4096,
                                std::max<std::size_t>(1, bytes.size() / 4));
        const std::size_t at =
          std::uniform_int_distribution<std::size_t>(0, bytes.size() - n)(rng);
        std::uniform_int_distribution<int> byte(0, 255);
        for (std::size_t i = 0; i < n; ++i)
          bytes[at + i] = char(byte(rng));
      }
    std::ofstream(out, std::ios::binary) << bytes;
  }

  struct Outcome
  {
    bool        exited = false;
    int         status = -1;
    std::string err;
  };

  // `shearband ARGS` in `dir`, under a 120 s timeout (a hang ends as status
  // 124).
  Outcome
  run_binary(const fs::path &dir, const std::string &args)
  {
    const std::string cmd = "cd " + quote(dir.string()) + " && timeout 120 " +
                            quote(SHEARBAND_BINARY) + " " + args +
                            " > out.txt 2> err.txt";
    const int raw = std::system(cmd.c_str());
    Outcome   o;
    o.exited = WIFEXITED(raw);
    o.status = o.exited ? WEXITSTATUS(raw) : -1;
    o.err    = slurp(dir / "err.txt");
    return o;
  }

  // A clean end: exit 0, or exit 2 with an error that names the file.
  void
  check_clean_exit(const Outcome &o, const std::string &file)
  {
    INFO("exit " << o.status << ": " << o.err);
    REQUIRE(o.exited);
    CHECK((o.status == 0 || o.status == 2));
    if (o.status == 2)
      CHECK(o.err.find(file) != std::string::npos);
  }

  constexpr unsigned corruptions = 8;

} // namespace

TEST_CASE(
  "fuzz: a corrupted checkpoint is refused or resumes to the clean state",
  "[fuzz]")
{
  const fs::path    dir = scratch("checkpoint");
  const std::string scene =
    std::string(SHEARBAND_SOURCE_DIR) + "/inputs/split_bottom_ci.prm";
  const std::string fixed =
    " --threads 1 -q --set 'averaging/enabled=false' --set 'dem/load balance=fixed'";
  REQUIRE(run_binary(dir,
                     "dem " + quote(scene) +
                       " -o base --set 'dem/end time=0.05'" + fixed)
            .status == 0);
  const std::string resume =
    "dem " + quote(scene) + " --resume --set 'dem/end time=0.06'" + fixed;
  fs::copy(dir / "base", dir / "clean", fs::copy_options::recursive);
  REQUIRE(run_binary(dir, resume + " -o clean").status == 0);
  const Hdf5File clean((dir / "clean" / "checkpoint.h5").string(),
                       Hdf5File::Mode::read);
  int            refused = 0;
  for (unsigned k = 0; k < corruptions; ++k)
    {
      const std::string run = "k" + std::to_string(k);
      fs::copy(dir / "base", dir / run, fs::copy_options::recursive);
      corrupt(dir / "base" / "checkpoint.h5", dir / run / "checkpoint.h5", k);
      const Outcome o = run_binary(dir, resume + " -o " + run);
      check_clean_exit(o, "checkpoint.h5");
      if (o.status == 2)
        {
          ++refused;
          continue;
        }
      const Hdf5File resumed((dir / run / "checkpoint.h5").string(),
                             Hdf5File::Mode::read);
      for (const char *name : {"/particles/x",
                               "/particles/y",
                               "/particles/z",
                               "/particles/vx",
                               "/particles/vy",
                               "/particles/vz"})
        {
          INFO("corruption " << k << ": " << name);
          CHECK(resumed.read_double(name) == clean.read_double(name));
        }
    }
  CHECK(refused >
        0); // the corruptions reach the data, or the pass tests nothing
}

TEST_CASE(
  "fuzz: corrupted text inputs end cleanly: scene, law, LAMMPS dump, Gmsh mesh",
  "[fuzz]")
{
  const fs::path dir = scratch("text");
  // The files the DEM-free commands read, clean: they run with exit 0.
  const std::string scene = (dir / "couette.prm").string();
  std::ofstream(scene)
    << "subsection geometry\n set type = couette\n set inner radius = 0.05\n"
       " set outer radius = 0.1\n set split radius = 0.075\n set fill height = 0.0125\n set bottom = free\nend\n"
       "subsection continuum\n set refinements = 1\n set pressure = constant\nend\n";
  const std::string law = (dir / "law.json").string();
  std::ofstream(law)
    << R"({"model": "power_law", "parameters": {"mu_ref": 0.4, "gamma_dot_ref": 1.0, "n": 0.5}})";
  const std::string mesh = (dir / "mesh.msh").string();
  test::write_msh(mesh, 0, 1, 2, 2);
  const std::string box = (dir / "box.prm").string();
  std::ofstream(box)
    << "subsection geometry\n set type = box\n set box size = 0.01, 0.01\n set fill height = 0.01\nend\n"
       "subsection particles\n set mean radius = 0.001\n set radius min = 0.001\n"
       " set radius max = 0.001\nend\n"
       "subsection dem\n set time step = 1e-5\nend\n"
       "subsection averaging\n set dr = 0.0025\n set dz = 0.0025\n set block interval = 0\nend\n";
  const std::string dump = (dir / "particles.dump").string();
  {
    std::ofstream f(dump);
    for (int s = 0; s < 3; ++s)
      {
        f << "ITEM: TIMESTEP\n"
          << 100 * s
          << "\nITEM: NUMBER OF ATOMS\n4\nITEM: BOX BOUNDS pp pp fm\n0 0.01\n0 0.01\n0 0.02\n"
          << "ITEM: ATOMS id x y z radius vx vy vz\n";
        for (int i = 0; i < 4; ++i)
          f << i + 1 << " " << 0.002 + 0.002 * i << " 0.005 "
            << 0.001 + 0.002 * i << " 0.001 0.01 0 " << -0.001 * s << "\n";
      }
  }
  struct Kind
  {
    std::string file,
      args; // the clean file, the command reading it (FILE stands for it)
  };
  const std::vector<Kind> kinds = {
    {scene, "params FILE"},
    {law, "predict " + quote(scene) + " --law FILE -o out"},
    {mesh,
     "predict " + quote(scene) + " --law " + quote(law) +
       " -o out --set 'continuum/mesh file=FILE'"},
    {dump, "average FILE --scene " + quote(box) + " -o out"},
  };
  for (const auto &kind : kinds)
    {
      auto command = [&](const std::string &file) {
        std::string a = kind.args;
        a.replace(a.find("FILE"), 4, quote(file));
        return a;
      };
      INFO("clean " << kind.file);
      REQUIRE(run_binary(dir, command(kind.file)).status == 0);
      for (unsigned k = 0; k < corruptions; ++k)
        {
          const fs::path bad = dir / ("bad_" + std::to_string(k) + "_" +
                                      fs::path(kind.file).filename().string());
          corrupt(kind.file, bad, k);
          fs::remove_all(dir / "out");
          INFO(bad.string());
          check_clean_exit(run_binary(dir, command(bad.string())),
                           bad.filename().string());
        }
    }
}
