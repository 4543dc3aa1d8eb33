target_sources(maghead_core PRIVATE
  static_detector.cpp
  hold_detector.cpp
  hard_iron_filter.cpp
  heading_filter.cpp
  calibration_procedure.cpp
  estimator.cpp
  online_hard_iron.cpp
  vehicle_calibration.cpp
  vehicle_learning.cpp
  travel_direction.cpp)
if(NOT MAGHEAD_SANITIZE)
  # The per-sample path (bench_estimation, maghead-offline): at -O3 GCC unrolls the small
  # fixed-size Eigen products fully, about 20 % fewer instructions per sample than -O2.
  set_source_files_properties(heading_filter.cpp online_hard_iron.cpp estimator.cpp static_detector.cpp
                              vehicle_learning.cpp
                              TARGET_DIRECTORY maghead_core PROPERTIES COMPILE_OPTIONS "-O3")
endif()
