// shearband: the command-line program (DESIGN.md §6). A thin main over
// shearband::cli::run (app/cli.cc), which parses the command line, reads and
// checks the scene and calls the stages.
#include <iostream>
#include <string>
#include <vector>

#include "app/cli.h"
#include "continuum/continuum.h"

int
main(int argc, char **argv)
{
  const int status =
    shearband::cli::run(std::vector<std::string>(argv + 1, argv + argc),
                        std::cout,
                        std::cerr);
  shearband::continuum::finalize_mpi(); // if predict started MPI
  return status;
}
