# One folder per test area; each adds its executables with maghead_add_test().
if(MAGHEAD_TSAN)
  # The TSan build: the daemon's threads, in its own unit tests and as a process.
  foreach(area support daemon magheadd)
    add_subdirectory(${area})
  endforeach()
  return()
endif()
file(GLOB test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(test_dir ${test_dirs})
  if(EXISTS ${test_dir}/CMakeLists.txt)
    add_subdirectory(${test_dir})
  endif()
endforeach()
