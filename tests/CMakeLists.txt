# tests/: one Catch2 executable from every tests/test_*.cc, registered with CTest
# test case by test case (ctest -R "param|cli" runs a subset).
file(GLOB SHEARBAND_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cc)
add_executable(shearband_tests catch_main.cc ${SHEARBAND_TEST_SOURCES})
target_link_libraries(shearband_tests PRIVATE shearband_dem shearband_interop shearband_parameters shearband_cli shearband_common shearband_laws shearband_continuum
                                              Catch2::Catch2 OpenMP::OpenMP_CXX)
target_compile_options(shearband_tests PRIVATE ${SHEARBAND_WARNINGS})
# The command-line tests run the real program.
target_compile_definitions(shearband_tests PRIVATE SHEARBAND_BINARY="$<TARGET_FILE:shearband>"
                                                   SHEARBAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                   SHEARBAND_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp")
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/tmp)
add_dependencies(shearband_tests shearband)

include(Catch)
catch_discover_tests(shearband_tests WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
