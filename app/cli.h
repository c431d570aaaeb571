// The command line of `shearband` as a function, so that main() is a one-liner
// and the tests can run the program's logic in-process (starting the binary
// costs ~0.5 s of dynamic linking of deal.II and its dependencies).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace shearband::cli
{

  // Runs `shearband ARGS...` (ARGS without the program name). Normal output
  // goes to OUT, the one-line error messages to ERR, the DEM's progress lines
  // to the progress stream. Returns the exit status: 0 success; 1 a run that
  // had to stop (RunError, I/O); 2 bad input (InputError) or a usage error; 3 a
  // stage that is not implemented yet.
  int
  run(const std::vector<std::string> &args,
      std::ostream                   &out,
      std::ostream                   &err);

  // The progress stream (std::cerr unless set): the DEM's lines while it runs,
  // live, also when a caller captures ERR (shearband run points it at its
  // console and run.log). Returns the previous one.
  std::ostream *
  set_progress_stream(std::ostream *stream);

} // namespace shearband::cli
