# Benchmarks, one folder per area, each added with maghead_add_benchmark(); `make bench` runs them.
file(GLOB bench_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(bench_dir ${bench_dirs})
  if(EXISTS ${bench_dir}/CMakeLists.txt)
    add_subdirectory(${bench_dir})
  endif()
endforeach()
