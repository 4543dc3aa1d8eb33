# cmake -DINPUT=<file.COF> -DOUTPUT=<file.cpp> -DSYMBOL=<name> -P embed_cof.cmake
# Writes a C++ source that holds the coefficient file's text as a std::string_view constant in
# maghead::geomag::detail, so the library needs no file at run time.
file(READ "${INPUT}" cof_text)
if(cof_text MATCHES "\\)cof\"")
  message(FATAL_ERROR "${INPUT} contains the raw-string delimiter )cof\"; cannot embed it")
endif()
file(WRITE "${OUTPUT}.tmp"
  "// Generated from ${INPUT} by embed_cof.cmake; do not edit.\n"
  "#include <string_view>\n\n"
  "namespace maghead::geomag::detail {\n"
  "extern const std::string_view ${SYMBOL};\n"
  "const std::string_view ${SYMBOL} = R\"cof(${cof_text})cof\";\n"
  "}  // namespace maghead::geomag::detail\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
