# compare/: the compare and report stages (a run directory's fields against its
# predictions -> summary.json, compare.xmf; the report page). Reads the solvers'
# files; no deal.II headers.
add_library(shearband_compare STATIC compare.cc compare.h report.cc band_validation.cc band_validation.h
                                     stage_values.cc stage_values.h)
target_include_directories(shearband_compare PUBLIC ${PROJECT_SOURCE_DIR})
# The report script (report.py) and the run loader it imports (scripts/shearband_io.py)
# are compiled into the program: the report stage writes them beside the report it
# makes and runs them.
function(shearband_embed source name)
  set(header ${PROJECT_BINARY_DIR}/generated/${name}.h)
  add_custom_command(
    OUTPUT ${header}
    COMMAND ${CMAKE_COMMAND} -DIN=${source} -DOUT=${header} -DNAME=${name} -P ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
    DEPENDS ${source} ${PROJECT_SOURCE_DIR}/cmake/embed_text.cmake
    COMMENT "shearband: embedding ${source}")
  target_sources(shearband_compare PRIVATE ${header})
endfunction()
shearband_embed(${CMAKE_CURRENT_SOURCE_DIR}/report.py report_script)
shearband_embed(${PROJECT_SOURCE_DIR}/scripts/shearband_io.py run_loader_script)
target_include_directories(shearband_compare PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_link_libraries(shearband_compare PUBLIC shearband_laws shearband_common)
target_compile_options(shearband_compare PRIVATE ${SHEARBAND_WARNINGS})
target_compile_definitions(shearband_compare PRIVATE SHEARBAND_VERSION="${PROJECT_VERSION}")
