// shearband's one JSON reader and writer (summary.json, law.json, stages.json,
// dem_summary.json, convergence.json): written atomically
// (common/atomic_file.h), two-space indented; a number that is not finite is
// written as null (nlohmann::json's dump: JSON has no NaN).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

namespace shearband
{

  void
  write_json_file(const std::string &path, const nlohmann::json &document);

  // Throws InputError naming the file for a missing file or invalid JSON.
  nlohmann::json
  read_json_file(const std::string &path);

} // namespace shearband
