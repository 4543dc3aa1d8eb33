maghead_add_test(test_xbus LABEL unit
  SOURCES test_framer.cpp test_mtdata2.cpp test_messages.cpp test_session.cpp test_sample_tracker.cpp
  LIBS maghead_core)
# maghead-dump is a tool (not in the sanitizer build): its test runs the program on the captures.
maghead_add_test(test_xbus_dump LABEL replay SOURCES test_dump.cpp LIBS maghead_core)
