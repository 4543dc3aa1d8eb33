# Run at build time (cmake -P) by the maghead_git_revision target: writes OUTPUT, a header with
# MAGHEAD_GIT_REVISION, only when the revision changed, so that a build at the same commit
# recompiles nothing. Inputs: SOURCE_DIR, OUTPUT, OVERRIDE (the MAGHEAD_GIT_REVISION cache
# variable; wins when set, for builds from a tarball or a packager's tree).
set(revision "${OVERRIDE}")
if(revision STREQUAL "")
  find_package(Git QUIET)
  if(GIT_FOUND)
    # Only this source tree's own repository: a tarball unpacked inside another checkout must not
    # report that checkout's commit.
    execute_process(COMMAND ${GIT_EXECUTABLE} -C ${SOURCE_DIR} rev-parse --show-toplevel
                    OUTPUT_VARIABLE toplevel RESULT_VARIABLE toplevel_result
                    OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    if(toplevel_result EQUAL 0)
      file(REAL_PATH "${toplevel}" toplevel)
      file(REAL_PATH "${SOURCE_DIR}" source_dir)
    endif()
    if(toplevel_result EQUAL 0 AND toplevel STREQUAL source_dir)
      execute_process(COMMAND ${GIT_EXECUTABLE} -C ${SOURCE_DIR} describe --always --dirty --abbrev=7
                      OUTPUT_VARIABLE revision RESULT_VARIABLE describe_result
                      OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      if(NOT describe_result EQUAL 0)
        set(revision "")
      endif()
    endif()
  endif()
endif()
if(revision STREQUAL "")
  set(revision "unknown")
endif()
string(REPLACE "\"" "\\\"" revision "${revision}")  # a tag may hold a quote

set(content "#pragma once\n// Generated at build time by cmake/GitRevision.cmake.\n#define MAGHEAD_GIT_REVISION \"${revision}\"\n")
set(old "")
if(EXISTS "${OUTPUT}")
  file(READ "${OUTPUT}" old)
endif()
if(NOT old STREQUAL content)
  file(WRITE "${OUTPUT}" "${content}")
endif()
