# maghead-report is a Python script (matplotlib draws the figures): the build copies it into
# build/bin with the version and the git revision filled in, and installs that copy.
set(report_out ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/maghead-report)
set(revision_header ${CMAKE_BINARY_DIR}/generated/common/git_revision.hpp)
add_custom_command(OUTPUT ${report_out}
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/maghead-report -DOUTPUT=${report_out}
          -DVERSION=${PROJECT_VERSION} -DREVISION_HEADER=${revision_header}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/fill_version.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/maghead-report ${CMAKE_CURRENT_SOURCE_DIR}/fill_version.cmake
          ${revision_header} maghead_git_revision
  COMMENT "maghead-report with version ${PROJECT_VERSION}")
add_custom_target(maghead-report ALL DEPENDS ${report_out})
set_target_properties(maghead-report PROPERTIES MAGHEAD_PROGRAM_PATH ${report_out})
install(PROGRAMS ${report_out} DESTINATION bin)
