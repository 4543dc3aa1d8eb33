# Warnings for our own targets (maghead_set_warnings), sanitizers for the whole sanitizer builds.

function(maghead_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
    -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
    -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  if(MAGHEAD_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

if(MAGHEAD_SANITIZE)
  set(MAGHEAD_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_compile_options(${MAGHEAD_SANITIZER_FLAGS})
  add_link_options(${MAGHEAD_SANITIZER_FLAGS})
endif()
if(MAGHEAD_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

# libFuzzer needs clang; fuzz targets are built only when the compiler can do it.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer")
check_cxx_source_compiles("
  #include <cstdint>
  #include <cstddef>
  extern \"C\" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }" MAGHEAD_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_FLAGS)
