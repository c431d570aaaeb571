# The embedded DEM engine. Depends on common only (no deal.II headers here).
add_library(shearband_dem STATIC
  geometry.cc particles.cc system.cc list_build.cc thread_schedule.cc
  integrator.cc neighbour_search.cc periodic_images.cc load_balance.cc preparation.cc checkpoint.cc vtu_output.cc run.cc parameters.cc)
target_include_directories(shearband_dem PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_dem PUBLIC shearband_common PRIVATE OpenMP::OpenMP_CXX Eigen3::Eigen)
# No fused multiply-add contraction: a DEM run is chaotic, so a rounding that
# depends on how the compiler fuses (the CPU of the build under -march=native,
# the layout of the source) grows into a different realization. With it off the
# engine computes exactly what the source says, on any x86-64 build, and a
# refactor can be checked bit for bit (bench/neutrality.sh).
target_compile_options(shearband_dem PRIVATE ${SHEARBAND_WARNINGS} -O3 -ffp-contract=off)
if(SHEARBAND_NATIVE)
  target_compile_options(shearband_dem PRIVATE -march=native)
endif()
