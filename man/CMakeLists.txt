# Man pages for every program, made by help2man from its --help and --version: the text a user
# sees in the terminal stays the one description, and a new option reaches the man page with the
# next build. <program>.h2m adds what --help has no room for (files, see also).
find_program(HELP2MAN_EXECUTABLE help2man)
if(NOT HELP2MAN_EXECUTABLE)
  message(STATUS "Man pages: off (no help2man; apt-get install help2man, or `make deps`)")
  return()
endif()

# program section "one-line description"
set(man_pages
  "magheadd|8|real-time vehicle heading from an Xsens MTi, published over LCM"
  "maghead-sim|1|emulated Xsens MTi-G710 with ground truth"
  "maghead-dump|1|decode a raw Xsens Xbus byte stream into JSON lines"
  "maghead-offline|1|run magheadd's estimator on a recorded file"
  "maghead-monitor|1|live table of magheadd's heading and status"
  "maghead-calibrate|1|guide magheadd's hard-iron calibration"
  "maghead-report|1|a session or a drive as one web page: figures and tables of its heading error"
  "maghead-log|1|record a session of a running magheadd"
  "maghead-replay|1|replay a recorded session through magheadd's estimator and compare")
set(man_outputs)
foreach(entry ${man_pages})
  string(REPLACE "|" ";" fields "${entry}")
  list(GET fields 0 program)
  list(GET fields 1 section)
  list(GET fields 2 description)
  if(NOT TARGET ${program})
    message(FATAL_ERROR "man/CMakeLists.txt names ${program}, which is not a target")
  endif()
  set(output ${CMAKE_CURRENT_BINARY_DIR}/${program}.${section})
  # A script (a custom target) names its file in MAGHEAD_PROGRAM_PATH; an executable is its target file.
  get_target_property(program_path ${program} MAGHEAD_PROGRAM_PATH)
  if(NOT program_path)
    set(program_path $<TARGET_FILE:${program}>)
  endif()
  set(include_args --include=${CMAKE_CURRENT_SOURCE_DIR}/common.h2m)
  set(depends ${CMAKE_CURRENT_SOURCE_DIR}/common.h2m)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${program}.h2m)
    list(APPEND include_args --include=${CMAKE_CURRENT_SOURCE_DIR}/${program}.h2m)
    list(APPEND depends ${CMAKE_CURRENT_SOURCE_DIR}/${program}.h2m)
  endif()
  add_custom_command(OUTPUT ${output}
    COMMAND ${HELP2MAN_EXECUTABLE} --no-info --section=${section} --name=${description}
            ${include_args} --output=${output} ${program_path}
    DEPENDS ${program} ${depends}
    COMMENT "help2man: ${program}.${section}"
    VERBATIM)
  list(APPEND man_outputs ${output})
  install(FILES ${output} DESTINATION share/man/man${section})
endforeach()
add_custom_target(man_pages ALL DEPENDS ${man_outputs})

# Every program has a page: one left out of the list above fails the configure.
file(GLOB tool_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*)
foreach(tool_dir ${tool_dirs})
  get_filename_component(tool ${tool_dir} NAME)
  if(TARGET ${tool} AND NOT man_pages MATCHES "(^|;)${tool}\\|")
    message(FATAL_ERROR "man/CMakeLists.txt: ${tool} has no man page entry")
  endif()
endforeach()
