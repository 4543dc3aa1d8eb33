# maghead-log: records a session of a running magheadd (LCM event log, configuration, session.yaml).
add_executable(maghead-log main.cpp)
target_link_libraries(maghead-log PRIVATE maghead_revision maghead_tools_common maghead_settings maghead_wire)
maghead_set_warnings(maghead-log)
install(TARGETS maghead-log RUNTIME DESTINATION bin)
