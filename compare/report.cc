// The report stage: scripts/report.py renders DIR/summary.json and the files
// it names into DIR/report/index.html.
#include <cstdlib>
#include <filesystem>
#include <string>

#include "common/errors.h"
#include "compare/compare.h"

namespace shearband::pipeline
{

  namespace fs = std::filesystem;

  std::string
  report(const std::string &dir, std::ostream &out)
  {
    const std::string script =
      std::string(SHEARBAND_SOURCE_DIR) + "/scripts/report.py";
    const char       *python = std::getenv("SHEARBAND_PYTHON");
    const std::string interpreter =
      python && *python ? python : "/usr/bin/python3";
    if (!fs::exists(script))
      throw RunError("the report script " + script + " is missing");
    const std::string command =
      "'" + interpreter + "' '" + script + "' '" + dir + "'";
    const int status = std::system(command.c_str());
    if (status != 0)
      throw RunError(
        "the report failed (" + command + " exited with " +
        std::to_string(status) +
        "; it needs Debian's python3-matplotlib and python3-h5py for /usr/bin/python3)");
    const std::string index =
      (fs::path(dir) / "report" / "index.html").string();
    out << "shearband report: " << index << "\n";
    return index;
  }

} // namespace shearband::pipeline
