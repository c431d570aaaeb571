# common/: the data contracts shared by every stage.

# Scene, the error types, the contact-law closed forms, the HDF5 layer, the scene
# file reader (parameters.cc, over the tables the modules declare). No deal.II.
# The code's identity (common/code_version.h): git describe, regenerated at every build.
add_custom_target(shearband_code_version
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${PROJECT_BINARY_DIR}/generated/shearband_code_version.h
          -DPROJECT_VERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/code_version.cmake
  BYPRODUCTS ${PROJECT_BINARY_DIR}/generated/shearband_code_version.h
  COMMENT "shearband: git describe")
add_library(shearband_common STATIC hdf5_file.cc band_fit.cc fields_file.cc field_units.cc lammps_dump.cc xdmf.cc atomic_file.cc json_file.cc directory_lock.cc code_version.cc
                              parameter_table.cc parameters.cc)
add_dependencies(shearband_common shearband_code_version)
target_include_directories(shearband_common PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(shearband_common PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_compile_features(shearband_common PUBLIC cxx_std_17)
# Boost's property tree reads JSON scene files (parameters.cc); header-only.
find_package(Boost REQUIRED)
target_link_libraries(shearband_common PUBLIC shearband_hdf5 nlohmann_json::nlohmann_json PRIVATE ZLIB::ZLIB Boost::headers)
target_compile_options(shearband_common PRIVATE ${SHEARBAND_WARNINGS})
