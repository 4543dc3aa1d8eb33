# maghead_add_test(<name> LABEL unit|integration|replay SOURCES ... [LIBS ...])
# One Catch2 executable per test area; each TEST_CASE becomes a CTest test carrying the label.
# Integration tests run inside a private network namespace (test/netns-run), so that LCM's UDP
# multicast never leaves this machine. The sanitizer build keeps only the unit tests.

include(Catch)

add_library(maghead_catch_main OBJECT ${CMAKE_SOURCE_DIR}/test/catch_main.cpp)
target_link_libraries(maghead_catch_main PUBLIC Catch2::Catch2)

function(maghead_add_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  if(NOT T_LABEL MATCHES "^(unit|integration|replay)$")
    message(FATAL_ERROR "maghead_add_test(${name}): LABEL must be unit, integration or replay")
  endif()
  if(MAGHEAD_SANITIZE AND NOT T_LABEL STREQUAL "unit")
    return()
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE maghead_catch_main ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    MAGHEAD_SHARED_DIR="${MAGHEAD_SHARED_DIR}"
    MAGHEAD_DATA_DIR="${MAGHEAD_DATA_DIR}"
    MAGHEAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  maghead_set_warnings(${name})
  if(T_LABEL STREQUAL "integration")
    set_target_properties(${name} PROPERTIES CROSSCOMPILING_EMULATOR ${CMAKE_SOURCE_DIR}/test/netns-run)
  endif()
  # TIMEOUT only guards against a hang; speed is measured by the benchmarks.
  catch_discover_tests(${name} PROPERTIES LABELS ${T_LABEL} TIMEOUT 600)
endfunction()
