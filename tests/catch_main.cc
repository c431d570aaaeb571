// Catch's main, and MPI's end: the continuum tests start MPI on first use
// (continuum::ensure_mpi); it is finalised here, after every test's solvers are
// gone.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include "continuum/continuum.h"

int
main(int argc, char *argv[])
{
  const int status = Catch::Session().run(argc, argv);
  shearband::continuum::finalize_mpi();
  return status;
}
