# Run at every build (the target shearband_code_version): writes OUT with the source tree's
# `git describe --always --dirty` and the project version. configure_file rewrites OUT only
# when its text changes, so only common/code_version.cc recompiles after a commit.
find_package(Git QUIET)
set(SHEARBAND_GIT "no git")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --abbrev=12
                  WORKING_DIRECTORY ${SRC} OUTPUT_VARIABLE describe RESULT_VARIABLE status
                  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(status EQUAL 0 AND describe)
    set(SHEARBAND_GIT "${describe}")
  endif()
endif()
configure_file(${SRC}/cmake/code_version.h.in ${OUT} @ONLY)
