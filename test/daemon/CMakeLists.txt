maghead_add_test(test_daemon_parts LABEL unit
  SOURCES test_spsc_queue.cpp test_lcm_channel_filter.cpp test_byte_source.cpp test_options.cpp test_latency_stats.cpp
          test_lcm_publisher.cpp test_usb_latency.cpp test_lcm_codec.cpp
          test_estimator_pipeline.cpp
  LIBS magheadd_lib maghead_test_support)
