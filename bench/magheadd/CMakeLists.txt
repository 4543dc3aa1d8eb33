if(TARGET magheadd)
  # The floor the latency benchmark compares magheadd with (not a benchmark itself).
  add_executable(latency_floor_relay latency_floor_relay.cpp)
  target_link_libraries(latency_floor_relay PRIVATE magheadd_lib maghead_core maghead_lcmtypes)
  maghead_set_warnings(latency_floor_relay)
  maghead_add_benchmark(magheadd_latency SOURCES bench_latency.cpp
    LIBS maghead_core maghead_lcmtypes maghead_test_support Threads::Threads)
  add_dependencies(bench_magheadd_latency magheadd latency_floor_relay)
  target_compile_definitions(bench_magheadd_latency PRIVATE MAGHEAD_NETNS_RUN="${CMAKE_SOURCE_DIR}/test/netns-run")
  # utime against the emulator's truth, arrival stamping beside the clock model.
  maghead_add_benchmark(magheadd_clock SOURCES bench_clock.cpp LIBS maghead_lcmtypes maghead_test_support)
  add_dependencies(bench_magheadd_clock magheadd maghead-sim)
  target_compile_definitions(bench_magheadd_clock PRIVATE MAGHEAD_NETNS_RUN="${CMAKE_SOURCE_DIR}/test/netns-run")
endif()
