# Generates C++ headers and Python modules from lcmtypes/*.lcm into the build tree at build time.
#   C++:    ${CMAKE_BINARY_DIR}/lcmtypes/cpp/maghead/<type>.hpp   (#include "maghead/heading_t.hpp")
#   Python: ${CMAKE_BINARY_DIR}/lcmtypes/python/maghead/<type>.py (PYTHONPATH=build/lcmtypes/python)

function(maghead_generate_lcmtypes target lcm_dir)
  file(GLOB lcm_files CONFIGURE_DEPENDS ${lcm_dir}/*.lcm)
  set(cpp_dir ${CMAKE_BINARY_DIR}/lcmtypes/cpp)
  set(py_dir ${CMAKE_BINARY_DIR}/lcmtypes/python)
  set(outputs)
  foreach(lcm_file ${lcm_files})
    get_filename_component(type_name ${lcm_file} NAME_WE)
    list(APPEND outputs ${cpp_dir}/maghead/${type_name}.hpp ${py_dir}/maghead/${type_name}.py)
  endforeach()
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${cpp_dir} ${py_dir}
    COMMAND ${LCM_GEN_EXECUTABLE} --cpp --cpp-std c++11 --cpp-hpath ${cpp_dir} ${lcm_files}
    COMMAND ${LCM_GEN_EXECUTABLE} --python --ppath ${py_dir} ${lcm_files}
    DEPENDS ${lcm_files}
    COMMENT "lcm-gen: C++ and Python types from lcmtypes/"
    VERBATIM)
  add_custom_target(${target}_generate DEPENDS ${outputs})
  add_library(${target} INTERFACE)
  add_dependencies(${target} ${target}_generate)
  # SYSTEM: the generated code is not ours to warn about.
  target_include_directories(${target} SYSTEM INTERFACE ${cpp_dir})
  target_link_libraries(${target} INTERFACE PkgConfig::LCM)
endfunction()
