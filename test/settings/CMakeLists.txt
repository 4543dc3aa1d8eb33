# The configuration and calibration files, read and written as magheadd and the tools do, and
# the command line.
maghead_add_test(test_settings LABEL unit
  SOURCES test_config.cpp test_calibration_store.cpp test_user_file.cpp test_command_line.cpp
  LIBS maghead_settings)

# The fuzzer writes what it finds into the build tree; the seeds in fuzz/corpus stay as they are.
set(SETTINGS_FUZZ_WORK_CORPUS ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus)
file(MAKE_DIRECTORY ${SETTINGS_FUZZ_WORK_CORPUS})
maghead_add_fuzzer(settings SOURCES fuzz/fuzz_settings.cpp LIBS maghead_settings RUNS 20000
  CORPUS ${SETTINGS_FUZZ_WORK_CORPUS} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus)
