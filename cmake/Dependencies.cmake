# Every dependency comes from Debian's packages; `make deps` (scripts/install-deps) installs them.
# Each failure names the package to install.

find_package(PkgConfig)
if(NOT PkgConfig_FOUND)
  message(FATAL_ERROR "pkg-config not found: apt-get install pkg-config (or run `make deps`)")
endif()

macro(maghead_require_pkgconfig prefix module debian_packages)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET ${module})
  if(NOT ${prefix}_FOUND)
    message(FATAL_ERROR "${module} not found by pkg-config: apt-get install ${debian_packages} (or run `make deps`)")
  endif()
endmacro()

# Debian's LCM 1.3.1 ships no CMake package: use its pkg-config file (which needs glib's).
maghead_require_pkgconfig(LCM lcm "liblcm-dev libglib2.0-dev")
maghead_require_pkgconfig(GLIB glib-2.0 "libglib2.0-dev")  # GHmac: the commands' HMAC-SHA256
maghead_require_pkgconfig(SERIALPORT libserialport "libserialport-dev")

find_program(LCM_GEN_EXECUTABLE lcm-gen)
if(NOT LCM_GEN_EXECUTABLE)
  message(FATAL_ERROR "lcm-gen not found: apt-get install liblcm-bin (or run `make deps`)")
endif()

macro(maghead_require_package name debian_package)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR "${name} not found: apt-get install ${debian_package} (or run `make deps`)")
  endif()
endmacro()

maghead_require_package(Eigen3 libeigen3-dev 3.3 NO_MODULE)
maghead_require_package(spdlog libspdlog-dev)
maghead_require_package(yaml-cpp libyaml-cpp-dev)
maghead_require_package(Catch2 catch2 2)
maghead_require_package(LibLZMA liblzma-dev)  # the tests' reader of data/broad/*.cols.xz
find_package(Threads REQUIRED)

# Debian's yaml-cpp 0.7 exports the target without a namespace.
if(TARGET yaml-cpp AND NOT TARGET yaml-cpp::yaml-cpp)
  add_library(yaml-cpp::yaml-cpp ALIAS yaml-cpp)
endif()
