// Checks the commands share (cli.cc, commands.cc). Internal to app/.
#pragma once

#include <ostream>
#include <stdexcept>
#include <string>

#include "common/scene.h"

namespace shearband::cli
{

  // A malformed command line (unknown subcommand or flag, missing argument),
  // or options that do not go together: exit status 2.
  class UsageError : public std::runtime_error
  {
  public:
    using std::runtime_error::runtime_error;
  };

  // An input path that must exist, as a file or (directory) a directory;
  // InputError naming it otherwise.
  void
  require_exists(const std::string &path,
                 const std::string &what,
                 bool               directory);

  // --resume with a scene whose physics differ from the checkpoint's run is
  // refused, naming the entry.
  void
  check_resume_scene(const Scene &scene, const std::string &checkpoint);


} // namespace shearband::cli
