maghead_add_test(test_estimation LABEL unit
  SOURCES test_hard_iron_filter.cpp
  LIBS maghead_core)
