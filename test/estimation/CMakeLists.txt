maghead_add_test(test_estimation LABEL unit
  SOURCES test_hard_iron_filter.cpp test_heading_filter.cpp test_heading_filter_updates.cpp test_sim_accuracy.cpp
          test_disturbance_recovery.cpp test_estimator_phases.cpp test_unplug.cpp
          test_vehicle_calibration.cpp test_vehicle_learning.cpp test_vehicle_learning_model.cpp
          test_hold_detector.cpp test_travel_direction.cpp
  LIBS maghead_core)
maghead_add_test(test_maghead_offline LABEL replay
  SOURCES test_offline_tool.cpp
  LIBS maghead_core maghead_settings maghead_tools_common maghead_test_support)
maghead_add_test(test_static_detector_broad LABEL replay
  SOURCES test_static_detector_broad.cpp test_free_mode_broad.cpp
  LIBS maghead_core maghead_test_support)
