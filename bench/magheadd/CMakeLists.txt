if(TARGET magheadd)
  maghead_add_benchmark(magheadd_latency SOURCES bench_latency.cpp
    LIBS maghead_core maghead_lcmtypes maghead_test_support Threads::Threads)
  add_dependencies(bench_magheadd_latency magheadd)
  target_compile_definitions(bench_magheadd_latency PRIVATE MAGHEAD_NETNS_RUN="${CMAKE_SOURCE_DIR}/test/netns-run")
endif()
