# libFuzzer targets (configure with clang and -DVOXFUSE_FUZZ=ON; scripts/fuzz.sh does it).
# Each target is tests/fuzz/<name>.cpp defining LLVMFuzzerTestOneInput; adding one is one
# voxfuse_fuzz_target(<name>) line. Seeds committed under seeds/<name>/.
function(voxfuse_fuzz_target name)
  add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                                             ${PROJECT_SOURCE_DIR}/kernels ${PROJECT_SOURCE_DIR}/host)
  target_link_libraries(${name} PRIVATE voxfuse voxfuse_warnings voxfuse_cl_exceptions)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endfunction()

voxfuse_fuzz_target(fuzz_nifti_header)
voxfuse_fuzz_target(fuzz_raw_spec)
voxfuse_fuzz_target(fuzz_scene)
voxfuse_fuzz_target(fuzz_expression)
voxfuse_fuzz_target(fuzz_dicom)
