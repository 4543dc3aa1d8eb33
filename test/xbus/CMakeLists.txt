maghead_add_test(test_xbus LABEL unit
  SOURCES test_framer.cpp test_mtdata2.cpp test_messages.cpp test_session.cpp test_sample_tracker.cpp
          test_sample_stream.cpp
  LIBS maghead_core)
# maghead-dump is a tool (not in the sanitizer build): its test runs the program on the captures.
maghead_add_test(test_xbus_dump LABEL replay SOURCES test_dump.cpp LIBS maghead_core maghead_test_support)

# The fuzzer writes what it finds into the build tree; the seeds in fuzz/corpus stay as they are.
set(XBUS_FUZZ_WORK_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus)
file(MAKE_DIRECTORY ${XBUS_FUZZ_WORK_CORPUS})
maghead_add_fuzzer(xbus SOURCES fuzz/fuzz_xbus.cpp LIBS maghead_core RUNS 5000
  CORPUS ${XBUS_FUZZ_WORK_CORPUS} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
