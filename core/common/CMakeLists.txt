target_sources(maghead_core PRIVATE version.cpp)
configure_file(version_config.hpp.in ${CMAKE_BINARY_DIR}/generated/common/version_config.hpp @ONLY)
target_include_directories(maghead_core PRIVATE ${CMAKE_BINARY_DIR}/generated)

# The git revision is asked at every build, not at configure time: a configure-time value would
# go stale with each commit built in the same tree. Cheap (one git call), and the header is
# rewritten only when the revision changes.
set(MAGHEAD_GIT_REVISION "" CACHE STRING "Revision that --version reports instead of asking git (builds outside a git checkout)")
add_custom_target(maghead_git_revision
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
          -DOUTPUT=${CMAKE_BINARY_DIR}/generated/common/git_revision.hpp
          -DOVERRIDE=${MAGHEAD_GIT_REVISION} -P ${CMAKE_SOURCE_DIR}/cmake/GitRevision.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/common/git_revision.hpp
  VERBATIM)
# A library of its own, linked by the programs only: the revision changes with every commit, and
# inside maghead_core it would relink every test executable after each one (10 minutes at -j1).
add_library(maghead_revision STATIC ${CMAKE_CURRENT_SOURCE_DIR}/revision.cpp)
target_include_directories(maghead_revision PRIVATE ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(maghead_revision PUBLIC maghead_core)
add_dependencies(maghead_revision maghead_git_revision)
maghead_set_warnings(maghead_revision)
