target_sources(maghead_core PRIVATE version.cpp)
configure_file(version_config.hpp.in ${CMAKE_BINARY_DIR}/generated/common/version_config.hpp @ONLY)
target_include_directories(maghead_core PRIVATE ${CMAKE_BINARY_DIR}/generated)
