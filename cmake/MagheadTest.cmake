# maghead_add_test(<name> LABEL unit|integration|replay|regress SOURCES ... [LIBS ...] [PROGRAMS ...])
# PROGRAMS: executables of ours the test runs as processes (built before it).
# One Catch2 executable per test area; each TEST_CASE becomes a CTest test carrying the label.
# Integration tests run inside a private network namespace (test/netns-run), so that LCM's UDP
# multicast never leaves this machine. The ASan build keeps only the unit tests, the TSan build
# only the daemon's (test/CMakeLists.txt).

include(Catch)

add_library(maghead_catch_main OBJECT ${CMAKE_SOURCE_DIR}/test/catch_main.cpp)
target_link_libraries(maghead_catch_main PUBLIC Catch2::Catch2)

function(maghead_add_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS;PROGRAMS" ${ARGN})
  if(NOT T_LABEL MATCHES "^(unit|integration|replay|regress)$")
    message(FATAL_ERROR "maghead_add_test(${name}): LABEL must be unit, integration, replay or regress")
  endif()
  if(MAGHEAD_SANITIZE AND NOT T_LABEL STREQUAL "unit")
    return()
  endif()
  # CTest takes a ';' in a test name as a list separator (the case is split and never runs) and
  # Catch takes a leading '-' as an option: refuse both here rather than lose a test silently.
  foreach(source ${T_SOURCES})
    file(READ ${CMAKE_CURRENT_SOURCE_DIR}/${source} text)
    string(REGEX MATCH "TEST_CASE\\(\"(-|[^\"]*;)[^\"]*\"" bad_name "${text}")
    if(bad_name)
      message(FATAL_ERROR "${source}: ${bad_name}: a test name must not contain ';' nor start with '-'")
    endif()
  endforeach()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE maghead_catch_main ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    MAGHEAD_DATA_DIR="${MAGHEAD_DATA_DIR}"
    MAGHEAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    MAGHEAD_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  maghead_set_warnings(${name})
  if(T_PROGRAMS)
    add_dependencies(${name} ${T_PROGRAMS})
  endif()
  if(T_LABEL STREQUAL "integration")
    set_target_properties(${name} PROPERTIES CROSSCOMPILING_EMULATOR ${CMAKE_SOURCE_DIR}/test/netns-run)
  endif()
  # TIMEOUT only guards against a hang; speed is measured by the benchmarks.
  catch_discover_tests(${name} PROPERTIES LABELS ${T_LABEL} TIMEOUT 600)
endfunction()

# maghead_add_benchmark(<name> SOURCES ... [LIBS ...]): an executable build/bin/bench_<name> that
# prints its figures; `make bench` runs every one of them. Not part of `make test`.
function(maghead_add_benchmark name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  if(MAGHEAD_SANITIZE OR MAGHEAD_TSAN)
    return()
  endif()
  add_executable(bench_${name} ${B_SOURCES})
  target_link_libraries(bench_${name} PRIVATE ${B_LIBS})
  target_include_directories(bench_${name} PRIVATE ${CMAKE_SOURCE_DIR}/bench)  # support/
  target_compile_definitions(bench_${name} PRIVATE
    MAGHEAD_DATA_DIR="${MAGHEAD_DATA_DIR}"
    MAGHEAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  maghead_set_warnings(bench_${name})
endfunction()

# maghead_add_fuzzer(<name> SOURCES ... [LIBS ...] [CORPUS dir...]): a libFuzzer target
# build/bin/fuzz_<name>, built only in the sanitizer build with clang. A short, seeded run is a
# unit test there (so it runs in `make test`); long runs are documented in the README.
function(maghead_add_fuzzer name)
  cmake_parse_arguments(F "" "RUNS" "SOURCES;LIBS;CORPUS" ${ARGN})
  if(NOT MAGHEAD_SANITIZE OR NOT MAGHEAD_HAVE_LIBFUZZER)
    return()
  endif()
  if(NOT F_RUNS)
    set(F_RUNS 200000)
  endif()
  add_executable(fuzz_${name} ${F_SOURCES})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_${name} PRIVATE ${F_LIBS})
  maghead_set_warnings(fuzz_${name})
  add_test(NAME fuzz_${name}_short_run
    COMMAND fuzz_${name} -seed=1 -runs=${F_RUNS} ${F_CORPUS})
  set_tests_properties(fuzz_${name}_short_run PROPERTIES LABELS unit TIMEOUT 600)
endfunction()
