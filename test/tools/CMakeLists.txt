# The LCM tools as real processes, over UDP multicast in test/netns-run's private namespace.
if(NOT TARGET maghead-monitor)
  return()  # the sanitizer build has no tools
endif()
maghead_add_test(test_tools LABEL integration
  SOURCES test_monitor.cpp test_calibrate.cpp test_python_example.cpp
  LIBS maghead_test_support maghead_tools_common maghead_lcmtypes PROGRAMS maghead-monitor maghead-calibrate maghead-sim)
# maghead-report (a Python script) on make demo's drive, rendered by headless Chromium where there is one.
# The README's session of make demo's drive: maghead-log, magheadd, maghead-replay, maghead-report.
maghead_add_test(test_report LABEL integration SOURCES test_report.cpp
  LIBS maghead_test_support maghead_lcmtypes PROGRAMS maghead-report maghead-offline maghead-sim maghead-log
  maghead-replay magheadd)
maghead_add_test(test_session LABEL integration SOURCES test_session.cpp
  LIBS maghead_test_support maghead_lcmtypes PROGRAMS maghead-log maghead-replay magheadd maghead-sim)
maghead_add_test(test_tools_parts LABEL unit SOURCES test_truth_table.cpp LIBS maghead_tools_common maghead_test_support)

# The Python example runs only where LCM's Python binding is importable. MAGHEAD_PYTHON chooses the
# interpreter: `make` passes build/test-venv's, where `make test` installs test/python-requirements.txt.
set(MAGHEAD_PYTHON python3 CACHE STRING "Python interpreter for the Python example's test")
execute_process(COMMAND ${MAGHEAD_PYTHON} -c "import lcm" RESULT_VARIABLE python_lcm_missing
  OUTPUT_QUIET ERROR_QUIET)
if(python_lcm_missing EQUAL 0)
  find_program(python_path NAMES ${MAGHEAD_PYTHON} NO_CACHE)
  target_compile_definitions(test_tools PRIVATE MAGHEAD_PYTHON_WITH_LCM="${python_path}"
    MAGHEAD_LCMTYPES_PYTHON_DIR="${CMAKE_BINARY_DIR}/lcmtypes/python")
  message(STATUS "Python example test: ${python_path} (it has lcm)")
else()
  message(STATUS "Python example test: off (${MAGHEAD_PYTHON} cannot import lcm; pip install lcm to run it)")
endif()

# The README's first recipe: make demo's script as make runs it, the emulated drive through
# magheadd and maghead-monitor. It must print the drive's heading error after calibration, under
# 1 deg, and the calibration magheadd saved.
add_test(NAME "make demo's drive ends with its heading error under 1 deg and the calibration saved"
  COMMAND ${CMAKE_SOURCE_DIR}/tools/demo/run ${CMAKE_BINARY_DIR})
set_tests_properties("make demo's drive ends with its heading error under 1 deg and the calibration saved"
  PROPERTIES LABELS integration TIMEOUT 300
  PASS_REGULAR_EXPRESSION "after 250\\.0 s +samples [1-9][0-9]*, rmse 0\\.[0-9]+ deg.*hard_iron")
