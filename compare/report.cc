// The report stage: report.py renders DIR/summary.json and the files it names
// into DIR/report/index.html. The script and the run loader it imports are
// part of the program (compiled in from compare/report.py and
// scripts/shearband_io.py), so a report is made by the code of the binary that
// made the run, and the report folder holds the script that drew it.
#include <cstdlib>
#include <filesystem>
#include <string>

#include "common/atomic_file.h"
#include "common/errors.h"
#include "compare/compare.h"
#include "report_script.h"
#include "run_loader_script.h"

namespace shearband::pipeline
{

  namespace fs = std::filesystem;

  std::string
  report_scripts()
  {
    return std::string(embedded::report_script) + embedded::run_loader_script;
  }

  std::string
  report(const std::string &dir, std::ostream &out)
  {
    const fs::path folder = fs::path(dir) / "report";
    fs::create_directories(folder);
    const std::string script = (folder / "report.py").string();
    write_file_atomic(script, embedded::report_script);
    write_file_atomic((folder / "shearband_io.py").string(),
                      embedded::run_loader_script);
    const char       *python = std::getenv("SHEARBAND_PYTHON");
    const std::string interpreter =
      python && *python ? python : "/usr/bin/python3";
    const std::string command =
      "'" + interpreter + "' '" + script + "' '" + dir + "'";
    const int status = std::system(command.c_str());
    if (status != 0)
      throw RunError(
        "the report failed (" + command + " exited with " +
        std::to_string(status) +
        "; it needs Debian's python3-matplotlib and python3-h5py for /usr/bin/python3)");
    const std::string index = (folder / "index.html").string();
    out << "shearband report: " << index << "\n";
    return index;
  }

} // namespace shearband::pipeline
