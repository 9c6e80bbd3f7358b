# Benchmarks: one case per stage, printing JSON figures (see bench/README.md).
get_filename_component(VOXFUSE_BENCH_DATA "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
file(GLOB VOXFUSE_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src IN LISTS VOXFUSE_BENCHES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/kernels ${PROJECT_SOURCE_DIR}/host)
  target_compile_definitions(${name} PRIVATE VOXFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_definitions(${name} PRIVATE VOXFUSE_BENCH_DATA="${VOXFUSE_BENCH_DATA}")
  target_link_libraries(${name} PRIVATE voxfuse voxfuse_warnings voxfuse_cl_exceptions CLI11::CLI11)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  if(name STREQUAL "bench_serve")  # an HTTP client of the viewer
    target_link_libraries(${name} PRIVATE PkgConfig::HTTPLIB)
  endif()
  if(name STREQUAL "bench_roofline")
    target_link_libraries(${name} PRIVATE voxfuse_roofline)
  endif()
endforeach()

# Every bench's command line: --help prints the usage without measuring, a bad value or an
# unknown option is one error line and exit status 1 (bench/check_cli.cmake).
if(VOXFUSE_BUILD_TESTS)
  set(VOXFUSE_BENCH_BAD_bench_render "--size 0|--size 3.5|--only no-such-case|--method-size 0")
  set(VOXFUSE_BENCH_BAD_bench_classify "no-such-mode|speed extra|--reps 1.5")
  set(VOXFUSE_BENCH_BAD_bench_roofline "--mfloats 0|--mfloats 99999")
  set(VOXFUSE_BENCH_BAD_bench_slices "--props 0|--props 17")
  set(VOXFUSE_BENCH_BAD_bench_resample "--reps 0|--ref-reps x")
  set(VOXFUSE_BENCH_BAD_bench_surfaces "--ref-reps 0")
  set(VOXFUSE_BENCH_BAD_bench_serve "--frames 0|--frames x")
  foreach(src IN LISTS VOXFUSE_BENCHES)
    get_filename_component(name ${src} NAME_WE)
    add_test(NAME bench_cli.${name}
             COMMAND ${CMAKE_COMMAND} -DBIN=$<TARGET_FILE:${name}> -DNAME=${name}
                     "-DBAD=${VOXFUSE_BENCH_BAD_${name}}" -P ${CMAKE_CURRENT_SOURCE_DIR}/check_cli.cmake)
    set_tests_properties(bench_cli.${name} PROPERTIES LABELS "cpu" TIMEOUT 120)
  endforeach()
endif()

# bench/render_vs_vtk.py's command line: --help, and a bad value refused in one line before
# anything runs.
if(VOXFUSE_BUILD_TESTS)
  add_test(NAME bench_cli.render_vs_vtk_help
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/render_vs_vtk.py --help)
  add_test(NAME bench_cli.render_vs_vtk_bad
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/render_vs_vtk.py --rounds 0)
  set_tests_properties(
    bench_cli.render_vs_vtk_bad PROPERTIES PASS_REGULAR_EXPRESSION
    "^render_vs_vtk.py: error: --rounds 0: at least one round\n$")
  set_tests_properties(bench_cli.render_vs_vtk_help bench_cli.render_vs_vtk_bad PROPERTIES
                       LABELS "cpu" TIMEOUT 60)
endif()
