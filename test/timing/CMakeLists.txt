maghead_add_test(test_clock_model LABEL unit SOURCES test_clock_model.cpp LIBS maghead_core)
