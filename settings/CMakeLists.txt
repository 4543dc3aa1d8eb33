# maghead_settings: the files a user writes or keeps, read and written in one place for the daemon
# and the tools: the YAML configuration (every key validated, with its line), the calibration
# file (one record per device id, written atomically), the command key, and the command line.
add_library(maghead_settings STATIC config.cpp calibration_store.cpp user_file.cpp command_key.cpp command_line.cpp)
target_include_directories(maghead_settings PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(maghead_settings PUBLIC maghead_core maghead_wire yaml-cpp::yaml-cpp)
maghead_set_warnings(maghead_settings)
