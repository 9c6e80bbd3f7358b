# Installs the voxfuse build tree BUILD into a fresh prefix under WORK and builds the consumer
# program (main.cpp, plus a file including every installed header) against it, through the
# CMake package (MODE=cmake) or pkg-config (MODE=pkgconfig); then runs it and, for the CMake
# mode, the installed CLI. Arguments: -DBUILD -DSOURCE -DWORK -DMODE -DCXX -DLIBDIR.
cmake_minimum_required(VERSION 3.21)

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "consumer (${MODE}): ${what} failed (${rc}):\n${out}")
  endif()
  set(run_output "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK})
set(prefix ${WORK}/prefix)
run("cmake --install" ${CMAKE_COMMAND} --install ${BUILD} --prefix ${prefix})

# Every public header compiles on its own terms in the installed tree, and none of them turns
# on the OpenCL C++ exceptions of the including code.
file(GLOB headers RELATIVE ${prefix}/include ${prefix}/include/voxfuse/*.hpp)
if(NOT headers)
  message(FATAL_ERROR "consumer (${MODE}): no header under ${prefix}/include/voxfuse")
endif()
set(all "// Every installed voxfuse header.\n")
foreach(h IN LISTS headers)
  string(APPEND all "#include <${h}>\n")
endforeach()
string(APPEND all "#ifdef CL_HPP_ENABLE_EXCEPTIONS\n#error \"CL_HPP_ENABLE_EXCEPTIONS forced\"\n#endif\n")
file(WRITE ${WORK}/all_headers.cpp "${all}")

if(MODE STREQUAL "cmake")
  run("configure" ${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/build -DCMAKE_BUILD_TYPE=Release
      -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_PREFIX_PATH=${prefix}
      -DVOXFUSE_CONSUMER_EXTRA=${WORK}/all_headers.cpp)
  run("build" ${CMAKE_COMMAND} --build ${WORK}/build)
  set(exe ${WORK}/build/consumer)
elseif(MODE STREQUAL "pkgconfig")
  find_program(PKG_CONFIG pkg-config)
  if(NOT PKG_CONFIG)
    message(FATAL_ERROR "consumer (pkgconfig): pkg-config not found")
  endif()
  set(ENV{PKG_CONFIG_PATH} ${prefix}/${LIBDIR}/pkgconfig)
  run("pkg-config --cflags --libs voxfuse" ${PKG_CONFIG} --cflags --libs voxfuse)
  string(STRIP "${run_output}" flags)
  separate_arguments(flags UNIX_COMMAND "${flags}")
  run("pkg-config --variable=libdir voxfuse" ${PKG_CONFIG} --variable=libdir voxfuse)
  string(STRIP "${run_output}" libdir)
  set(exe ${WORK}/consumer)
  run("compile" ${CXX} -std=c++17 -O1 ${SOURCE}/main.cpp ${WORK}/all_headers.cpp -o ${exe}
      ${flags} -Wl,-rpath,${libdir})
else()
  message(FATAL_ERROR "consumer: MODE is cmake or pkgconfig, not '${MODE}'")
endif()

run("running ${exe}" ${exe} ${WORK}/consumer.png)
message(STATUS "${run_output}")
if(MODE STREQUAL "cmake")
  run("the installed CLI" ${prefix}/bin/voxfuse --help)
endif()
