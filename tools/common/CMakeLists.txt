# Parts the LCM tools share: the wait loop (LCM + signals), the truth table
# and the words a person reads for the message enums.
add_library(maghead_tools_common STATIC csv.cpp truth_table.cpp lcm_wait.cpp words.cpp)
target_include_directories(maghead_tools_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(maghead_tools_common PUBLIC maghead_core maghead_settings maghead_wire)
maghead_set_warnings(maghead_tools_common)
