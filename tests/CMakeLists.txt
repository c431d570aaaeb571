# tests/: one Catch2 executable from every tests/test_*.cc, registered with CTest
# test case by test case (ctest -R "param|cli" runs a subset).
file(GLOB SHEARBAND_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cc)
add_executable(shearband_tests catch_main.cc ${SHEARBAND_TEST_SOURCES})
target_link_libraries(shearband_tests PRIVATE shearband_dem shearband_averaging shearband_interop shearband_cli shearband_common shearband_laws shearband_continuum shearband_flowfit
                                              Catch2::Catch2 OpenMP::OpenMP_CXX)
target_compile_options(shearband_tests PRIVATE ${SHEARBAND_WARNINGS})
# The command-line tests run the real program.
target_compile_definitions(shearband_tests PRIVATE SHEARBAND_BINARY="$<TARGET_FILE:shearband>"
                                                   SHEARBAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   SHEARBAND_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
                                                   SHEARBAND_MPIEXEC="${MPIEXEC_EXECUTABLE}")
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
add_dependencies(shearband_tests shearband)

include(Catch)
catch_discover_tests(shearband_tests WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# The MPI test (tests/test_mpi.cc, hidden from the discovery): mpirun -np 2 against one rank.
# As root (CI, this machine) OpenMPI's mpirun needs the two ALLOW variables; yield_when_idle
# keeps two oversubscribed ranks from spinning against each other on a shared 2-core machine.
add_test(NAME continuum_mpirun_two_ranks COMMAND shearband_tests "[mpi]")
set_tests_properties(continuum_mpirun_two_ranks PROPERTIES
                     WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} TIMEOUT 300
                     ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_mpi_yield_when_idle=1")
add_test(NAME python_shearband_io COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/test_shearband_io.py)  # the Python run-directory loader on synthetic files
# The include direction between the source folders (scripts/check_includes.py), and its self-test.
add_test(NAME include_direction COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/check_includes.py ${CMAKE_SOURCE_DIR})
add_test(NAME include_direction_self_test COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/check_includes.py --self-test)
# Every C++ file formatted by .clang-format (scripts/check_format.sh).
add_test(NAME clang_format COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check_format.sh)
# The pipeline on the CI scene (tests/test_pipeline.cc, hidden from the discovery): one
# run, the fixture, whose directory four cases read. The case that reruns in it goes
# after the two that only read it; the killed-and-resumed run has directories of its own.
if(POLICY CMP0110) # test names with spaces and colons
  cmake_policy(SET CMP0110 NEW)
endif()
set(SHEARBAND_PIPELINE_RUN "pipeline: shearband run on the CI scene")
set(SHEARBAND_PIPELINE_OUTPUTS "pipeline: every stage's output exists and parses")
set(SHEARBAND_PIPELINE_REPORT "pipeline: the report and the ParaView collection")
set(SHEARBAND_PIPELINE_RERUN "pipeline: a rerun redoes nothing and a changed entry only its stages")
set(SHEARBAND_PIPELINE_RESUME "pipeline: a run killed in the DEM resumes to the same summary")
add_test(NAME "${SHEARBAND_PIPELINE_RUN}" COMMAND shearband_tests "[pipeline_run]")
add_test(NAME "${SHEARBAND_PIPELINE_OUTPUTS}" COMMAND shearband_tests "[pipeline_outputs]")
add_test(NAME "${SHEARBAND_PIPELINE_REPORT}" COMMAND shearband_tests "[pipeline_report]")
add_test(NAME "${SHEARBAND_PIPELINE_RERUN}" COMMAND shearband_tests "[pipeline_rerun]")
add_test(NAME "${SHEARBAND_PIPELINE_RESUME}" COMMAND shearband_tests "[pipeline_resume]")
set_tests_properties("${SHEARBAND_PIPELINE_RUN}" PROPERTIES FIXTURES_SETUP pipeline_ci)
set_tests_properties("${SHEARBAND_PIPELINE_OUTPUTS}" "${SHEARBAND_PIPELINE_REPORT}" "${SHEARBAND_PIPELINE_RERUN}"
                     PROPERTIES FIXTURES_REQUIRED pipeline_ci RESOURCE_LOCK pipeline_ci_directory)
set_tests_properties("${SHEARBAND_PIPELINE_RERUN}" PROPERTIES
                     DEPENDS "${SHEARBAND_PIPELINE_OUTPUTS};${SHEARBAND_PIPELINE_REPORT}")
set_tests_properties("${SHEARBAND_PIPELINE_RESUME}" PROPERTIES FIXTURES_REQUIRED pipeline_ci)
set_tests_properties("${SHEARBAND_PIPELINE_RUN}" "${SHEARBAND_PIPELINE_OUTPUTS}" "${SHEARBAND_PIPELINE_REPORT}"
                     "${SHEARBAND_PIPELINE_RERUN}" "${SHEARBAND_PIPELINE_RESUME}"
                     PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

# deal.II reads our scene files and writes exactly the Scene::text we make of them
# (tests/dealii_scene_format.cc: the one test source that includes deal.II).
add_executable(dealii_scene_format dealii_scene_format.cc)
target_link_libraries(dealii_scene_format shearband_cli)
deal_ii_setup_target(dealii_scene_format)
add_test(NAME scene_text_is_dealii_short_prm COMMAND dealii_scene_format ${CMAKE_SOURCE_DIR}/inputs)
