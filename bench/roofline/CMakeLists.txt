# The roofline probes (a STREAM triad and an FMA loop) that bench_roofline and the suite's
# roofline chart measure the device with, and test_roofline checks: not part of the library.
# Their kernel and its shared header are embedded here (cmake/embed_file.cmake).
set(_roofline_gen ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(_roofline_sources "")
foreach(pair "roofline.cl:kKernel" "roofline_shared.h:kSharedHeader")
  string(REPLACE ":" ";" pair "${pair}")
  list(GET pair 0 file)
  list(GET pair 1 symbol)
  set(out ${_roofline_gen}/${file}.cpp)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/${file} -DOUT=${out}
            -DNAME=bench/roofline/${file} -DNAMESPACE=voxfuse::roofline_detail -DSYMBOL=${symbol}
            -P ${PROJECT_SOURCE_DIR}/cmake/embed_file.cmake
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${file} ${PROJECT_SOURCE_DIR}/cmake/embed_file.cmake
            ${PROJECT_SOURCE_DIR}/cmake/raw_chunks.cmake
    COMMENT "Embedding bench/roofline/${file}")
  list(APPEND _roofline_sources ${out})
endforeach()
add_library(voxfuse_roofline STATIC roofline.cpp ${_roofline_sources})
target_include_directories(voxfuse_roofline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(voxfuse_roofline PUBLIC voxfuse PRIVATE voxfuse_warnings voxfuse_cl_exceptions)
