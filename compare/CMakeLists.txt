# compare/: the compare and report stages (a run directory's fields against its
# predictions -> summary.json, compare.xmf; the report page). Reads the solvers'
# files; no deal.II headers.
add_library(shearband_compare STATIC compare.cc compare.h report.cc band_validation.cc band_validation.h
                                     stage_values.cc stage_values.h)
target_include_directories(shearband_compare PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_compare PUBLIC shearband_laws shearband_common)
target_compile_options(shearband_compare PRIVATE ${SHEARBAND_WARNINGS})
target_compile_definitions(shearband_compare PRIVATE SHEARBAND_VERSION="${PROJECT_VERSION}"
                                                     SHEARBAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
