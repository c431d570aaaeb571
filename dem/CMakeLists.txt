# The embedded DEM engine. Depends on common only (no deal.II headers here).
add_library(shearband_dem STATIC
  geometry.cc system.cc preparation.cc checkpoint.cc vtu_output.cc run.cc averaging.cc)
target_include_directories(shearband_dem PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_dem PUBLIC shearband_common PRIVATE OpenMP::OpenMP_CXX Eigen3::Eigen)
target_compile_options(shearband_dem PRIVATE ${SHEARBAND_WARNINGS} -O3)
if(SHEARBAND_NATIVE)
  target_compile_options(shearband_dem PRIVATE -march=native)
endif()
