maghead_add_test(test_xbus LABEL unit
  SOURCES test_framer.cpp test_mtdata2.cpp
  LIBS maghead_core)
