# vf_raw_chunks(TEXT OUT): TEXT as C++ raw string literals of at most 8000 characters each
# (adjacent literals concatenate; no chunk hits compiler string-length limits), or "" when
# empty. Shared by embed_kernels.cmake and embed_file.cmake.
function(vf_raw_chunks text out)
  string(LENGTH "${text}" n)
  set(chunks "")
  set(pos 0)
  while(pos LESS n)
    string(SUBSTRING "${text}" ${pos} 8000 piece)
    string(APPEND chunks "R\"VFK(${piece})VFK\"\n")
    math(EXPR pos "${pos} + 8000")
  endwhile()
  if(chunks STREQUAL "")
    set(chunks "\"\"")
  endif()
  set(${out} "${chunks}" PARENT_SCOPE)
endfunction()
