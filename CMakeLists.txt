# shearband: DEM-calibrated continuum solver for wide shear bands.
# Dependencies (all Debian packages; scripts/install-deps.sh installs them):
#   deal.II (libdeal.ii-dev), Eigen (libeigen3-dev), SUNDIALS (libsundials-dev),
#   HDF5, the OpenMPI flavour deal.II links (libhdf5-openmpi-dev), Catch2 (catch2),
#   nlohmann JSON (nlohmann-json3-dev), zlib (zlib1g-dev).
cmake_minimum_required(VERSION 3.16)

function(shearband_require found what package)
  if(NOT ${found})
    message(FATAL_ERROR "shearband: ${what} not found. Install the Debian package '${package}' "
                        "(or run: sudo bash scripts/install-deps.sh)")
  endif()
endfunction()

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Debug or Release (deal.II accepts only these)" FORCE)
endif()

find_package(deal.II 9.4 QUIET HINTS ${DEAL_II_DIR} /usr/share/deal.II/cmake /usr/lib/cmake/deal.II)
shearband_require(deal.II_FOUND "deal.II >= 9.4" libdeal.ii-dev)
deal_ii_initialize_cached_variables()

project(shearband VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SHEARBAND_NATIVE "Compile the DEM kernels for the build machine's CPU (-march=native)" ON)

find_package(Eigen3 3.3 QUIET NO_MODULE)
shearband_require(Eigen3_FOUND "Eigen 3" libeigen3-dev)

find_package(MPI QUIET COMPONENTS C CXX)
shearband_require(MPI_FOUND "MPI (OpenMPI)" libopenmpi-dev)

# deal.II links the OpenMPI HDF5: use exactly that one (DESIGN.md §8).
find_path(SHEARBAND_HDF5_INCLUDE hdf5.h PATHS /usr/include/hdf5/openmpi NO_DEFAULT_PATH)
find_library(SHEARBAND_HDF5_LIB hdf5 PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/hdf5/openmpi
             /usr/lib/x86_64-linux-gnu/hdf5/openmpi NO_DEFAULT_PATH)
if(SHEARBAND_HDF5_INCLUDE AND SHEARBAND_HDF5_LIB)
  set(SHEARBAND_HDF5_FOUND TRUE)
endif()
shearband_require(SHEARBAND_HDF5_FOUND "HDF5 (OpenMPI flavour)" libhdf5-openmpi-dev)
add_library(shearband_hdf5 INTERFACE)
target_include_directories(shearband_hdf5 SYSTEM INTERFACE ${SHEARBAND_HDF5_INCLUDE})
target_link_libraries(shearband_hdf5 INTERFACE ${SHEARBAND_HDF5_LIB} MPI::MPI_C)

find_library(SHEARBAND_CVODES_LIB sundials_cvodes)
find_path(SHEARBAND_CVODES_INCLUDE cvodes/cvodes.h)
if(SHEARBAND_CVODES_LIB AND SHEARBAND_CVODES_INCLUDE)
  set(SHEARBAND_SUNDIALS_FOUND TRUE)
endif()
shearband_require(SHEARBAND_SUNDIALS_FOUND "SUNDIALS CVODES" libsundials-dev)

find_package(OpenMP QUIET COMPONENTS CXX)
shearband_require(OpenMP_CXX_FOUND "OpenMP" "g++ (libgomp)")

find_package(nlohmann_json 3 QUIET)
shearband_require(nlohmann_json_FOUND "nlohmann JSON 3" nlohmann-json3-dev)

find_package(ZLIB QUIET)
shearband_require(ZLIB_FOUND "zlib" zlib1g-dev)

find_package(Catch2 2 QUIET)
shearband_require(Catch2_FOUND "Catch2" catch2)

include(CTest)

set(SHEARBAND_WARNINGS -Wall -Wextra -Wno-unused-parameter)

add_subdirectory(common)
add_subdirectory(dem)
add_subdirectory(averaging)
add_subdirectory(interop)
add_subdirectory(calibration)
add_subdirectory(continuum)
add_subdirectory(flowfit)
add_subdirectory(compare)
add_subdirectory(app)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
add_subdirectory(bench)
