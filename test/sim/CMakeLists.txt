maghead_add_test(test_sim_model LABEL unit SOURCES test_sim_model.cpp LIBS maghead_core)
