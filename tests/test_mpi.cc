// shearband predict under mpirun -np 2 against one rank (DESIGN.md §5: "one
// rank and two ranks agree"). Hidden from catch_discover_tests ([.]):
// tests/CMakeLists.txt registers it with the environment mpirun needs as root
// (OMPI_ALLOW_RUN_AS_ROOT...).
#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>

#include "common/fields_file.h"

using namespace shearband;

#ifndef SHEARBAND_MPIEXEC
#  error "tests/CMakeLists.txt must define SHEARBAND_MPIEXEC"
#endif

namespace
{

  // Runs a shell command, its output into `log`; returns the exit status.
  int
  run(const std::string &command, const std::string &log)
  {
    const int raw = std::system((command + " > " + log + " 2>&1").c_str());
    return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  }

  std::string
  read_text(const std::string &path)
  {
    std::ifstream     f(path);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }

} // namespace

TEST_CASE("continuum: mpirun -np 2 shearband predict agrees with one rank",
          "[.][mpi]")
{
  const std::string dir = "test_mpi";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  {
    // The seed cell at H = 24 mm, Q2 on 2 refinements (64 cells) + 1 Kelly
    // cycle: seconds.
    std::ofstream scene(dir + "/s.prm");
    scene
      << "subsection geometry\n set fill height = 0.024\nend\n"
         "subsection continuum\n set refinements = 2\n set adaptive cycles = 1\n set bulk density = 1200\nend\n";
    std::ofstream law(dir + "/law.json");
    law
      << R"({"model": "stretched_exponential", "parameters": {"mu_max": 0.35, "gamma_dot_0": 0.5, "alpha": 0.45, "beta": 10}})";
    std::ofstream nonlocal(dir + "/nonlocal.json");
    nonlocal
      << R"({"model": "nonlocal_fluidity", "parameters": {"mu_s": 0.3819, "b": 0.9377, "A": 0.48, "d": 0.0022, "rho_p": 2000}})";
  }
  const std::string binary = std::string("'") + SHEARBAND_BINARY + "'";
  const std::string mpirun =
    std::string("'") + SHEARBAND_MPIEXEC + "' -np 2 --oversubscribe ";
  const std::string predict =
    " predict " + dir + "/s.prm --law " + dir + "/law.json -o ";
  REQUIRE(run(binary + predict + dir + "/one", dir + "/one.log") == 0);
  const int status =
    run(mpirun + binary + predict + dir + "/two", dir + "/two.log");
  INFO(read_text(dir + "/two.log"));
  REQUIRE(status == 0);
  std::cout << read_text(dir + "/one.log") << read_text(dir + "/two.log");
  const FieldsData one = read_fields(dir + "/one/prediction.h5"),
                   two = read_fields(dir + "/two/prediction.h5");
  CHECK(one.numbers.at("mpi_ranks") == 1);
  CHECK(two.numbers.at("mpi_ranks") == 2);
  CHECK(one.numbers.at("n_dofs") ==
        two.numbers.at("n_dofs")); // the same Kelly-refined mesh
  REQUIRE(one.r == two.r);
  REQUIRE(one.z == two.z);
  // omega at every averaging bin centre (each found on its owning rank,
  // gathered to rank 0)
  double      diff     = 0;
  std::size_t compared = 0;
  for (std::size_t iz = 0; iz < one.n_z(); ++iz)
    for (std::size_t ir = 0; ir < one.n_r(); ++ir)
      {
        const double a = one.at("omega", iz, ir), b = two.at("omega", iz, ir);
        REQUIRE(std::isnan(a) == std::isnan(b));
        if (std::isnan(a))
          continue;
        diff = std::max(diff, std::abs(a - b));
        ++compared;
      }
  diff /= one.Omega;
  std::cout << "mpi: " << compared
            << " bin centres, max |omega_2 - omega_1| / Omega = " << diff
            << "\n";
  CHECK(compared > 100);
  CHECK(diff < 1e-8);
  // ParaView: prediction.pvd -> prediction.pvtu -> one .vtu per rank
  CHECK(std::filesystem::exists(dir + "/two/prediction_0.vtu"));
  CHECK(std::filesystem::exists(dir + "/two/prediction_1.vtu"));
  CHECK(read_text(dir + "/two/prediction.pvd").find("prediction.pvtu") !=
        std::string::npos);
  CHECK(read_text(dir + "/two/prediction.pvtu").find("prediction_1.vtu") !=
        std::string::npos);
  // the nonlocal model refuses more than one rank with an input error (exit 2)
  const int refused =
    run(mpirun + binary + " predict " + dir + "/s.prm --law " + dir +
          "/nonlocal.json -o " + dir + "/nl",
        dir + "/nl.log");
  INFO(read_text(dir + "/nl.log"));
  CHECK(refused == 2);
  CHECK(read_text(dir + "/nl.log")
          .find("nonlocal_fluidity runs on one MPI rank only") !=
        std::string::npos);
  std::filesystem::remove_all(dir);
}
