maghead_add_test(test_lcmtypes LABEL unit SOURCES test_lcm_roundtrip.cpp test_wire.cpp test_command_auth.cpp
  LIBS maghead_wire)
maghead_add_test(test_lcm_udpm LABEL integration SOURCES test_lcm_udpm.cpp LIBS maghead_lcmtypes)

# The fuzzer writes what it finds into the build tree; the seeds in fuzz/corpus stay as they are.
set(LCM_FUZZ_WORK_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus)
file(MAKE_DIRECTORY ${LCM_FUZZ_WORK_CORPUS})
maghead_add_fuzzer(lcm SOURCES fuzz/fuzz_lcm.cpp LIBS maghead_wire RUNS 50000
  CORPUS ${LCM_FUZZ_WORK_CORPUS} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
