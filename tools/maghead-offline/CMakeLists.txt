add_executable(maghead-offline main.cpp config.cpp input.cpp)
target_link_libraries(maghead-offline PRIVATE maghead_core yaml-cpp::yaml-cpp)
maghead_set_warnings(maghead-offline)
install(TARGETS maghead-offline RUNTIME DESTINATION bin)
