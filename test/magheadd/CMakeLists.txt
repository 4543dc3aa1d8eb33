# magheadd as a real process: configuration errors, replay, signals; with the simulator on a pty
# for the end-to-end tests. Integration label: they run inside test/netns-run.
maghead_add_test(test_magheadd LABEL integration
  SOURCES test_magheadd_process.cpp
  LIBS maghead_test_support maghead_lcmtypes)
add_dependencies(test_magheadd magheadd)
