maghead_add_test(test_geomag LABEL unit SOURCES test_wmm.cpp LIBS maghead_core)
