# calibration/: the constitutive laws (DESIGN.md §4) and, later, their calibration.

# The law value types: mu(gamma_dot, p) with derivatives, and law.json. No deal.II, so the
# calibration and the tests compile them quickly; the continuum solver links them.
add_library(shearband_laws STATIC laws.cc laws.h)
target_include_directories(shearband_laws PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(shearband_laws PUBLIC cxx_std_17)
target_link_libraries(shearband_laws PUBLIC nlohmann_json::nlohmann_json)
target_compile_options(shearband_laws PRIVATE ${SHEARBAND_WARNINGS})

# The calibration (issue #4): fields.h5 -> law.json. No deal.II: Eigen, nlohmann_json,
# SUNDIALS CVODES (the evolution law with forward sensitivities; cvodes, not cvode,
# because deal.II pulls idas with the same N_Vector symbols, DESIGN.md §8).
add_library(shearband_calibration STATIC least_squares.cc selection.cc fit_models.cc evolution.cc fluidity.cc calibrate.cc
                                         candidates.cc claims.cc fit_checks.cc fit_json.cc transient.cc
                                         synthetic.cc parameters.cc)
target_include_directories(shearband_calibration PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(shearband_calibration SYSTEM PRIVATE ${SHEARBAND_CVODES_INCLUDE})
target_link_libraries(shearband_calibration PUBLIC shearband_laws shearband_common Eigen3::Eigen
                                                   nlohmann_json::nlohmann_json
                                            PRIVATE ${SHEARBAND_CVODES_LIB})
# The build adds no optimisation flags of its own (deal.II's cached variables): the fits
# are Eigen-heavy, so optimise here like the DEM kernels do.
target_compile_options(shearband_calibration PRIVATE ${SHEARBAND_WARNINGS} -O2)
target_compile_definitions(shearband_calibration PRIVATE EIGEN_NO_DEBUG)
