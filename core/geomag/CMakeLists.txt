# The World Magnetic Model. The coefficient file ships in data/wmm/ and is turned into a C++
# source at build time, so the library does no file I/O.
set(wmm2025_cof ${MAGHEAD_DATA_DIR}/wmm/WMM2025.COF)
set(wmm2025_source ${CMAKE_BINARY_DIR}/generated/geomag/wmm2025_cof.cpp)
add_custom_command(
  OUTPUT ${wmm2025_source}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${wmm2025_cof} -DOUTPUT=${wmm2025_source} -DSYMBOL=kWmm2025Cof
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_cof.cmake
  DEPENDS ${wmm2025_cof} ${CMAKE_CURRENT_SOURCE_DIR}/embed_cof.cmake
  COMMENT "Embedding data/wmm/WMM2025.COF into the core library"
  VERBATIM)
# The command runs in this folder's scope; this target drives it before maghead_core compiles.
add_custom_target(maghead_wmm2025_embed DEPENDS ${wmm2025_source})
add_dependencies(maghead_core maghead_wmm2025_embed)

target_sources(maghead_core PRIVATE wmm.cpp calendar.cpp ${wmm2025_source})
