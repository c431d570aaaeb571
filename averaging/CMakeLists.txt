# Micro-macro averaging, above the DEM: the averager (common only) and the DEM's
# online averaging (a dem::RunObserver). No deal.II headers here.
add_library(shearband_averaging STATIC averaging.cc frames.cc online.cc parameters.cc)
target_include_directories(shearband_averaging PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_averaging PUBLIC shearband_dem shearband_common PRIVATE Eigen3::Eigen)
# The fields are sums over a chaotic run's frames: computed, like the DEM, exactly
# as the source says (dem/CMakeLists.txt). No errno from the maths functions:
# with it, a sqrt cannot be vectorised (nothing here reads errno).
target_compile_options(shearband_averaging PRIVATE ${SHEARBAND_WARNINGS} -O3 -ffp-contract=off -fno-math-errno)
if(SHEARBAND_NATIVE)
  target_compile_options(shearband_averaging PRIVATE -march=native)
endif()
