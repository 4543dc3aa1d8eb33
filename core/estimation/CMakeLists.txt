target_sources(maghead_core PRIVATE
  static_detector.cpp
  hard_iron_filter.cpp
  heading_filter.cpp
  calibration_procedure.cpp
  estimator.cpp
  online_hard_iron.cpp)
