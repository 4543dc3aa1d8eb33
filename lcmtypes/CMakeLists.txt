# The message types (C++ and Python generated into the build tree) and maghead_wire, the one
# decoder every program uses for bytes from the bus, and the commands' authentication.
maghead_generate_lcmtypes(maghead_lcmtypes ${CMAKE_CURRENT_SOURCE_DIR})

add_library(maghead_wire STATIC wire.cpp command_auth.cpp)
target_include_directories(maghead_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(maghead_wire PUBLIC maghead_lcmtypes PRIVATE PkgConfig::GLIB)
maghead_set_warnings(maghead_wire)
