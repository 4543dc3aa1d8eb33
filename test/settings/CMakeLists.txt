# The configuration and calibration files, read and written as magheadd and the tools do.
maghead_add_test(test_settings LABEL unit
  SOURCES test_config.cpp test_calibration_store.cpp
  LIBS maghead_settings)
