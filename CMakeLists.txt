cmake_minimum_required(VERSION 3.22)
# The one version of every program (--version), the package and CHANGELOG.md.
project(magheadd VERSION 0.1.0 DESCRIPTION "Real-time vehicle heading daemon for Xsens MTi" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(MAGHEAD_WERROR "Treat compiler warnings as errors" OFF)
option(MAGHEAD_SANITIZE "AddressSanitizer + UndefinedBehaviorSanitizer build of the core, unit tests and fuzzers" OFF)
option(MAGHEAD_TSAN "ThreadSanitizer build of the daemon and its tests (unit and integration)" OFF)
if(MAGHEAD_SANITIZE AND MAGHEAD_TSAN)
  message(FATAL_ERROR "MAGHEAD_SANITIZE and MAGHEAD_TSAN exclude each other: use two build trees")
endif()

# Every executable, tests included, lands in build/bin.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(MAGHEAD_DATA_DIR ${CMAKE_SOURCE_DIR}/data CACHE PATH "Data that ships with the project (tests, benchmarks and make eval read it)")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(Dependencies)
include(CompilerOptions)
include(LcmTypes)
include(MagheadTest)
include(Install)

add_subdirectory(lcmtypes)
add_subdirectory(core)
add_subdirectory(settings)
add_subdirectory(daemon)
if(NOT MAGHEAD_SANITIZE)
  add_subdirectory(tools)  # the TSan build's integration tests run the simulator and maghead-calibrate
endif()
if(NOT MAGHEAD_SANITIZE AND NOT MAGHEAD_TSAN)
  add_subdirectory(bench)
  add_subdirectory(man)
endif()

enable_testing()
add_subdirectory(test)
