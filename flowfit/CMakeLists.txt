# flowfit/: the calibration on the flow (DESIGN.md §4): a law fitted so that the continuum
# solution reproduces the DEM's omega/Omega. It uses calibration/ (the stress fits, the least
# squares) and continuum/ (the solver and its sensitivities); app/ uses it. No deal.II headers.
add_library(shearband_flowfit STATIC flow_calibration.cc flow_calibration.h)
target_include_directories(shearband_flowfit PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_flowfit PUBLIC shearband_calibration shearband_continuum shearband_laws shearband_common
                                               Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_options(shearband_flowfit PRIVATE ${SHEARBAND_WARNINGS} -O2)
target_compile_definitions(shearband_flowfit PRIVATE EIGEN_NO_DEBUG)
