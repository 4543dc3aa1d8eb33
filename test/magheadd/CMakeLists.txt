# magheadd as a real process: configuration errors, replay, signals; with the simulator on a pty
# for the end-to-end tests. Integration label: they run inside test/netns-run.
if(TARGET magheadd)
  maghead_add_test(test_magheadd LABEL integration
    SOURCES test_magheadd_process.cpp test_magheadd_sim.cpp test_magheadd_commands.cpp
    test_magheadd_raw.cpp test_magheadd_clock.cpp
    LIBS magheadd_lib maghead_test_support maghead_tools_common maghead_settings maghead_wire maghead_lcmtypes
    PROGRAMS magheadd maghead-sim maghead-calibrate)
endif()
