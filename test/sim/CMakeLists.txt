maghead_add_test(test_sim_model LABEL unit SOURCES test_sim_model.cpp LIBS maghead_core)
maghead_add_test(test_sim_device LABEL unit SOURCES test_sim_device.cpp LIBS maghead_core)
maghead_add_test(test_sim_stream LABEL unit SOURCES test_sim_stream.cpp LIBS maghead_core)
if(MAGHEAD_SANITIZE)
  # These tests step through minutes of simulated data; see core/sim/CMakeLists.txt.
  set_source_files_properties(test_sim_model.cpp test_sim_device.cpp test_sim_stream.cpp
                              PROPERTIES COMPILE_OPTIONS "-O2")
endif()
# Starts build/bin/maghead-sim on a pty and talks to it through termios.
maghead_add_test(test_sim_pty LABEL integration SOURCES test_sim_pty.cpp LIBS maghead_core maghead_test_support)
if(TARGET test_sim_pty AND TARGET maghead-sim)
  add_dependencies(test_sim_pty maghead-sim)
endif()
