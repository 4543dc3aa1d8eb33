# Device time to host time: the clock model (lower envelope of the arrival stamps).
target_sources(maghead_core PRIVATE clock_model.cpp utc_mapping.cpp)
