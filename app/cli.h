// The command line of `shearband` as a function, so that main() is a one-liner
// and the tests can run the program's logic in-process (starting the binary
// costs ~0.5 s of dynamic linking of deal.II and its dependencies).
#pragma once

#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "common/scene.h"
#include "dem/run.h"

namespace shearband::cli
{

  // Runs `shearband ARGS...` (ARGS without the program name). Normal output
  // goes to OUT, the one-line error messages to ERR, the DEM's progress lines
  // to std::cerr. Returns the exit status: 0 success; 1 a run that
  // had to stop (RunError, I/O); 2 bad input (InputError) or a usage error; 3 a
  // stage that is not implemented yet.
  int
  run(const std::vector<std::string> &args,
      std::ostream                   &out,
      std::ostream                   &err);

  // The exit status of BODY as run() gives it: its own, or 1, 2 or 3 for the
  // exceptions above, with their one-line message on ERR.
  int
  guarded(std::ostream &err, const std::function<int()> &body);

  // shearband dem on a scene already read: the checks, the DEM run with its
  // online averaging into output_directory, and the summary lines on OUT.
  // Throws InputError (bad input; a directory it created is removed) or
  // RunError.
  struct DemRequest
  {
    std::string   output_directory;
    bool          resume = false;
    bool          quiet  = false;
    std::ostream *log    = nullptr; // the progress lines; nullptr: std::cerr
  };
  dem::RunSummary
  run_dem(const Scene &scene, const DemRequest &request, std::ostream &out);

  // shearband calibrate: the fields file's law, of one family (model) or the
  // best, on the stresses or (flow) on the flow, written to law_path. The
  // calibration entries come from `scene`, else from the scene stored in the
  // fields file with `sets` applied.
  struct CalibrateRequest
  {
    std::string              fields_path, law_path;
    std::string              model; // "" = every family, the best
    bool                     flow = false;
    std::optional<Scene>     scene;
    std::vector<std::string> sets;
  };
  void
  run_calibrate(const CalibrateRequest &request, std::ostream &out);

  // shearband predict on a scene already read: the law file solved on the
  // scene's cell into DIR (prediction.h5, prediction.pvd), the summary lines
  // on OUT.
  void
  run_predict(const Scene       &scene,
              const std::string &law_file,
              const std::string &dir,
              std::ostream      &out);


} // namespace shearband::cli
