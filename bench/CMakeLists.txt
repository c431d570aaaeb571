# bench/: benchmarks (not tests); see README.md. The DEM benchmark is a script
# (run_dem_bench.sh); the calibration benchmark needs this helper for synthetic files.
add_executable(make_synthetic_fields make_synthetic_fields.cc)
target_link_libraries(make_synthetic_fields PRIVATE shearband_calibration)
target_compile_options(make_synthetic_fields PRIVATE ${SHEARBAND_WARNINGS})
add_executable(calibration_coverage calibration_coverage.cc)
target_link_libraries(calibration_coverage PRIVATE shearband_calibration)
target_compile_options(calibration_coverage PRIVATE ${SHEARBAND_WARNINGS} -O2)
# The cache-line round trip between two CPUs, which run_thread_scaling.sh prints.
find_package(Threads REQUIRED)
add_executable(core_round_trip core_round_trip.cc)
target_link_libraries(core_round_trip PRIVATE Threads::Threads)
target_compile_options(core_round_trip PRIVATE ${SHEARBAND_WARNINGS} -O2)
