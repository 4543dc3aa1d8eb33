# The simulator: an MTi-G710 with ground truth (motion, sensor errors, the emulated device).
target_sources(maghead_core PRIVATE params.cpp motion.cpp simulator.cpp)
