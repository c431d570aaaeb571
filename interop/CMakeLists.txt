# interop/: other DEM engines' files in and out (issue #7). No deal.II.
#  shearband_interop: LAMMPS/LIGGGHTS and MercuryDPM import through the averaging,
#                    and the LAMMPS/LIGGGHTS deck export. The dump reader is in common/.
add_library(shearband_interop STATIC import.cc export_lammps.cc)
target_include_directories(shearband_interop PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_interop PUBLIC shearband_averaging shearband_dem shearband_common)
target_compile_options(shearband_interop PRIVATE ${SHEARBAND_WARNINGS})
