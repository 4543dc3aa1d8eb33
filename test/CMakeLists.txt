# One folder per test area; each adds its executables with maghead_add_test().
file(GLOB test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(test_dir ${test_dirs})
  if(EXISTS ${test_dir}/CMakeLists.txt)
    add_subdirectory(${test_dir})
  endif()
endforeach()
