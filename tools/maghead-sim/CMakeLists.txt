# maghead-sim: the MTi-G710 emulator (model and protocol in core/sim; files, ptys and timing here).
add_executable(maghead-sim main.cpp)
target_link_libraries(maghead-sim PRIVATE maghead_revision maghead_core maghead_settings)
maghead_set_warnings(maghead-sim)
install(TARGETS maghead-sim RUNTIME DESTINATION bin)
