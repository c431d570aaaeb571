# interop/: other DEM engines' files in and out (issue #7). No deal.II.
#  shearband_dumpio: the LAMMPS text-dump reader (common + zlib only), also used by
#                    dem/ for particles/initial file;
#  shearband_interop: LAMMPS/LIGGGHTS and MercuryDPM import through dem's averaging,
#                    and the LAMMPS/LIGGGHTS deck export.
add_library(shearband_dumpio STATIC lammps_dump.cc)
target_include_directories(shearband_dumpio PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_dumpio PUBLIC shearband_common PRIVATE ZLIB::ZLIB)
target_compile_options(shearband_dumpio PRIVATE ${SHEARBAND_WARNINGS})

add_library(shearband_interop STATIC import.cc export_lammps.cc)
target_include_directories(shearband_interop PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(shearband_interop PUBLIC shearband_dem shearband_dumpio shearband_common)
target_compile_options(shearband_interop PRIVATE ${SHEARBAND_WARNINGS})
