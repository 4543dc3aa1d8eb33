maghead_add_test(test_xbus LABEL unit
  SOURCES test_framer.cpp test_mtdata2.cpp test_messages.cpp test_session.cpp test_sample_tracker.cpp
  LIBS maghead_core)
