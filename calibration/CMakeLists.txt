# calibration/: the constitutive laws (DESIGN.md §4) and, later, their calibration.

# The law value types: mu(gamma_dot, p) with derivatives, and law.json. No deal.II, so the
# calibration and the tests compile them quickly; the continuum solver links them.
add_library(shearband_laws STATIC laws.cc laws.h)
target_include_directories(shearband_laws PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_features(shearband_laws PUBLIC cxx_std_17)
target_link_libraries(shearband_laws PUBLIC nlohmann_json::nlohmann_json)
target_compile_options(shearband_laws PRIVATE ${SHEARBAND_WARNINGS})
