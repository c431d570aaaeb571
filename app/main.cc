// shearband: the command-line program (DESIGN.md §6). A thin main over
// shearband::cli::run (app/cli.cc), which parses the command line, reads and
// checks the scene and calls the stages.
#include <iostream>
#include <string>
#include <vector>

#include "app/cli.h"

int main(int argc, char** argv) {
  return shearband::cli::run(std::vector<std::string>(argv + 1, argv + argc), std::cout,
                             std::cerr);
}
