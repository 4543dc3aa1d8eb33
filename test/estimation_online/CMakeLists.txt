maghead_add_test(test_online_hard_iron LABEL unit
  SOURCES test_online_hard_iron_sim.cpp
  LIBS maghead_core)
maghead_add_test(test_online_hard_iron_broad LABEL replay
  SOURCES test_online_hard_iron_broad.cpp
  LIBS maghead_core maghead_test_support)
