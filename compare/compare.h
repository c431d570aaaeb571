// The compare and report stages: a run directory's DEM fields against every
// prediction in it (summary.json, compare.xmf), and the report page. Below the
// pipeline (app/), above the solvers: it reads their files.
#pragma once

#include <ostream>
#include <string>

#include "common/parameter_table.h"

namespace shearband::pipeline
{

  // fields.h5 against every prediction in DIR -> DIR/summary.json (returns its
  // path). Throws InputError when DIR has no fields.h5; without a prediction,
  // the DEM band only. SCENE_PARAMETERS reads the scenes stored in the fields.
  std::string
  compare(const std::string    &directory,
          const ParameterTable &scene_parameters,
          std::ostream         &out);

  // DIR/summary.json and the files it names -> DIR/report/index.html with PNG
  // figures, by report.py (compiled in, written to DIR/report/ with the run
  // loader it imports) under /usr/bin/python3 or $SHEARBAND_PYTHON. Returns
  // its path.
  std::string
  report(const std::string &directory, std::ostream &out);

  // The text of the scripts report() runs, for the report stage's hash.
  std::string
  report_scripts();

} // namespace shearband::pipeline
