# Helpers the tests share: running our programs as real processes, reading data/'s column files.
add_library(maghead_test_support STATIC child_process.cpp column_file.cpp readme_recipe.cpp)
target_include_directories(maghead_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(maghead_test_support PRIVATE MAGHEAD_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
target_link_libraries(maghead_test_support PRIVATE LibLZMA::LibLZMA)
maghead_set_warnings(maghead_test_support)
