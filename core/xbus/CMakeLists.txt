target_sources(maghead_core PRIVATE
  protocol.cpp
  frame.cpp
  mtdata2.cpp
  mtdata2_builder.cpp
  messages.cpp
  session.cpp
  sample_tracker.cpp
  sample_stream.cpp
  imu_sample.cpp)
