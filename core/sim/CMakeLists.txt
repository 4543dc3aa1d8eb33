# The simulator: an MTi-G710 with ground truth (motion, sensor errors, the emulated device).
set(maghead_sim_sources params.cpp motion.cpp simulator.cpp device.cpp csv.cpp)
target_sources(maghead_core PRIVATE ${maghead_sim_sources})
if(MAGHEAD_SANITIZE)
  # Unoptimised Eigen under ASan costs about 1 ms per simulated sample, and the tests simulate
  # minutes of data: optimise these files (still instrumented) so the sanitizer run stays short.
  list(TRANSFORM maghead_sim_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  set_source_files_properties(${maghead_sim_sources} TARGET_DIRECTORY maghead_core
                              PROPERTIES COMPILE_OPTIONS "-O2")
endif()
