maghead_add_test(test_sim_model LABEL unit SOURCES test_sim_model.cpp LIBS maghead_core)
if(MAGHEAD_SANITIZE)
  # These tests step through minutes of simulated data; see core/sim/CMakeLists.txt.
  set_source_files_properties(test_sim_model.cpp PROPERTIES COMPILE_OPTIONS "-O2")
endif()
