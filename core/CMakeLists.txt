# maghead_core: protocol and algorithms, with no I/O and no clocks. The daemon, the tools and the
# tests all link this one library. Each module folder adds its own sources.
add_library(maghead_core STATIC)
target_include_directories(maghead_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(maghead_core PUBLIC Eigen3::Eigen)
maghead_set_warnings(maghead_core)

file(GLOB module_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(module_dir ${module_dirs})
  if(EXISTS ${module_dir}/CMakeLists.txt)
    add_subdirectory(${module_dir})
  endif()
endforeach()
