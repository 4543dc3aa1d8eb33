# maghead-calibrate: the guided hard-iron calibration for a person holding the device.
add_executable(maghead-calibrate main.cpp)
target_link_libraries(maghead-calibrate PRIVATE maghead_revision maghead_tools_common maghead_settings)
maghead_set_warnings(maghead-calibrate)
install(TARGETS maghead-calibrate RUNTIME DESTINATION bin)
