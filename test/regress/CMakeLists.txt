# The regression suite (README.md, "Regression suite"): maghead-regress runs each case of cases/
# and compares with the expected files beside it. One CTest test per case, labelled regress; a
# file dropped into cases/ is picked up by the next build (the glob is re-checked).
if(MAGHEAD_SANITIZE OR MAGHEAD_TSAN)
  return()  # it runs the tools, which the ASan build leaves out (and TSan has nothing to find here)
endif()

add_executable(maghead-regress main.cpp regress_case.cpp compare.cpp)
target_link_libraries(maghead-regress PRIVATE maghead_core maghead_tools_common maghead_test_support)
target_compile_definitions(maghead-regress PRIVATE
  MAGHEAD_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  MAGHEAD_REGRESS_WORK_DIR="${CMAKE_BINARY_DIR}/regress")
maghead_set_warnings(maghead-regress)
add_dependencies(maghead-regress maghead-sim maghead-dump maghead-offline)

file(GLOB regress_cases CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/cases/*.case ${CMAKE_CURRENT_SOURCE_DIR}/cases/*.bin
  ${CMAKE_CURRENT_SOURCE_DIR}/cases/*.csv ${CMAKE_CURRENT_SOURCE_DIR}/cases/*.cols.xz)
foreach(case_file ${regress_cases})
  get_filename_component(case_name ${case_file} NAME)
  string(REGEX REPLACE "\\.(case|bin|csv|cols\\.xz)$" "" case_name ${case_name})
  add_test(NAME regress.${case_name} COMMAND maghead-regress ${case_file})
  set_tests_properties(regress.${case_name} PROPERTIES LABELS regress TIMEOUT 600)
endforeach()

# The comparator fails where it should: a perturbed expected file, within and beyond tolerance.
maghead_add_test(test_regress LABEL regress SOURCES test_regress.cpp compare.cpp
  LIBS maghead_test_support PROGRAMS maghead-regress)
