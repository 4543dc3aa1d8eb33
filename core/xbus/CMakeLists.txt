target_sources(maghead_core PRIVATE
  protocol.cpp
  frame.cpp
  mtdata2.cpp
  mtdata2_builder.cpp)
