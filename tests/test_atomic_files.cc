// common/atomic_file.h and common/json_file.h: a file appears whole or not at
// all, and the JSON writer never writes invalid JSON (a NaN becomes null).
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/atomic_file.h"
#include "common/errors.h"
#include "common/json_file.h"

namespace fs = std::filesystem;
using namespace shearband;

namespace
{

  std::string
  slurp(const fs::path &p)
  {
    std::ifstream     in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

} // namespace

TEST_CASE("atomic files: written whole, replaced whole, no temporary left",
          "[common]")
{
  const fs::path dir = fs::path(SHEARBAND_TEST_TMP) / "atomic";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "a.txt").string();
  write_file_atomic(path, std::string("first\0binary", 12));
  CHECK(slurp(path) == std::string("first\0binary", 12));
  write_file_atomic(path, "second");
  CHECK(slurp(path) == "second");
  CHECK_FALSE(fs::exists(temporary_path(path)));
  // Nothing to commit: an error naming both files, and the old file stays.
  CHECK_THROWS_WITH(commit_temporary(path),
                    Catch::Contains(temporary_path(path)) &&
                      Catch::Contains("a.txt"));
  CHECK(slurp(path) == "second");
  // A directory that does not exist: refused, nothing written.
  CHECK_THROWS_AS(write_file_atomic((dir / "no" / "b.txt").string(), "x"),
                  RunError);
}

TEST_CASE("the JSON writer: NaN is written as null, and the file reads back",
          "[common]")
{
  const std::string path = (fs::path(SHEARBAND_TEST_TMP) / "nan.json").string();
  write_json_file(
    path, {{"finite", 0.25}, {"not_a_number", std::nan("")}, {"list", {1, 2}}});
  const nlohmann::json back = read_json_file(path);
  CHECK(back["finite"] == 0.25);
  CHECK(back["not_a_number"].is_null());
  CHECK(back["list"][1] == 2);
  std::ofstream(path) << "{\"broken\": ";
  CHECK_THROWS_WITH(read_json_file(path),
                    Catch::Contains("nan.json") &&
                      Catch::Contains("not valid JSON"));
}
