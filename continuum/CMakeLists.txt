# continuum/: the deal.II finite-element solver for omega(r, z) (DESIGN.md §5).
# continuum.h is free of deal.II; the .cc files but parameters.cc (with the internal
# problem.h) are the deal.II translation units.
add_library(shearband_continuum STATIC solver.cc nonlinear_solve.cc nonlocal.cc sensitivity.cc output.cc gmsh_check.cc gmsh_check.h continuum.h problem.h
                               parameters.cc parameters.h)
target_include_directories(shearband_continuum PUBLIC ${PROJECT_SOURCE_DIR})
# deal_ii_setup_target() uses the plain target_link_libraries signature, so this target must too.
target_link_libraries(shearband_continuum shearband_laws shearband_common)
deal_ii_setup_target(shearband_continuum)
# deal.II's flags are for these sources only, not for everything that links the library.
set_property(TARGET shearband_continuum PROPERTY INTERFACE_COMPILE_OPTIONS "")
set_property(TARGET shearband_continuum PROPERTY INTERFACE_COMPILE_DEFINITIONS "")
