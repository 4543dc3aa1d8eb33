# Every program's --version names the one version (project(VERSION)) and the git revision. The
# programs are magheadd and each tools/ folder that builds a target of its own name, so a new
# tool is checked without being listed here.
file(GLOB tool_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*)
set(programs magheadd)
foreach(tool_dir ${tool_dirs})
  get_filename_component(tool ${tool_dir} NAME)
  list(APPEND programs ${tool})
endforeach()
foreach(program ${programs})
  if(TARGET ${program})  # the sanitizer build has only the daemon
    get_target_property(program_path ${program} MAGHEAD_PROGRAM_PATH)  # a script's file
    if(NOT program_path)
      set(program_path $<TARGET_FILE:${program}>)
    endif()
    add_test(NAME version_${program}
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check-version ${program_path} ${program} ${PROJECT_VERSION})
    set_tests_properties(version_${program} PROPERTIES LABELS unit TIMEOUT 60)
  endif()
endforeach()
