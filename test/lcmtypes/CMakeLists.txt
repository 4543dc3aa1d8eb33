maghead_add_test(test_lcmtypes LABEL unit SOURCES test_lcm_roundtrip.cpp LIBS maghead_lcmtypes)
maghead_add_test(test_lcm_udpm LABEL integration SOURCES test_lcm_udpm.cpp LIBS maghead_lcmtypes)
