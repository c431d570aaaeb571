# app/: the command-line program `shearband`. Its logic is the library
# shearband_cli (cli.cc: shearband::cli::run), which the tests also call
# in-process; main.cc is a one-line main over it.
add_library(shearband_cli STATIC cli.cc cli.h commands.cc command_checks.h pipeline.cc pipeline.h stage_book.h
                               scene_parameters.cc scene_parameters.h)
target_include_directories(shearband_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_cli PUBLIC shearband_compare shearband_dem shearband_averaging shearband_interop shearband_calibration shearband_continuum shearband_flowfit shearband_laws shearband_common)
target_compile_options(shearband_cli PRIVATE ${SHEARBAND_WARNINGS})
target_compile_definitions(shearband_cli PRIVATE SHEARBAND_VERSION="${PROJECT_VERSION}"
                                                 SHEARBAND_DEAL_II_VERSION="${DEAL_II_PACKAGE_VERSION}")

add_executable(shearband main.cc)
target_link_libraries(shearband PRIVATE shearband_cli)
target_compile_options(shearband PRIVATE ${SHEARBAND_WARNINGS})
# build/shearband, where users look for it.
set_target_properties(shearband PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS shearband RUNTIME DESTINATION bin)
