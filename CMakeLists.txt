# voxfuse: multimodal volume classification and fusion rendering on OpenCL.
cmake_minimum_required(VERSION 3.21)
project(voxfuse VERSION 0.1.0 LANGUAGES CXX)

# Tests and benchmarks build only when voxfuse is the top-level project (or asked for).
option(VOXFUSE_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(VOXFUSE_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(VOXFUSE_SHARED "Build libvoxfuse as a shared library (OFF: static, position-independent)" ON)
option(VOXFUSE_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VOXFUSE_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang; scripts/fuzz.sh)" OFF)
option(VOXFUSE_PYTHON "Build the Python package voxfuse (python/, needs pybind11)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

include(GNUInstallDirs)
find_package(OpenCL REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
# (Its config also needs /usr/bin/iconvert, hence openimageio-tools in install-deps.sh.)
# Debian 12's OpenImageIO target lists /usr/include/opencv4 even without OpenCV installed;
# keep only the include folders that exist rather than pulling in OpenCV's headers.
get_target_property(_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
set(_oiio_keep "")
foreach(d IN LISTS _oiio_inc)
  if(EXISTS "${d}")
    list(APPEND _oiio_keep "${d}")
  endif()
endforeach()
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_oiio_keep}")
find_package(CLI11 CONFIG REQUIRED)
# Debian 12's NIFTIConfig.cmake points at /usr/lib/libznz.so.3.0.0, which the package does
# not ship (it installs under the multiarch dir), so find nifti_clib by hand.
find_path(NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI2_LIBRARY nifti2 REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
# gzip output (NIfTI .nii.gz) through libdeflate, several times faster than zlib; Debian's
# libdeflate-dev 1.14 ships no CMake package.
find_path(LIBDEFLATE_INCLUDE_DIR libdeflate.h REQUIRED)
find_library(LIBDEFLATE_LIBRARY deflate REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(Threads REQUIRED)
# Mesh simplification (voxfuse surfaces --simplify): meshoptimizer, as issue 5 names it;
# Debian's libmeshoptimizer-dev ships the CMake package (target meshoptimizer::meshoptimizer).
find_package(meshoptimizer CONFIG REQUIRED)
# DICOM input through GDCM (Debian's libgdcm-dev): it parses classic and enhanced
# multi-frame files and decodes the compressed transfer syntaxes (JPEG, JPEG-LS, JPEG 2000,
# RLE) with its own codecs, so no further codec library is needed. Its config exports the
# targets without namespace; gdcmMSFF brings gdcmDSED, gdcmDICT and gdcmCommon.
find_package(GDCM 3.0 CONFIG REQUIRED)

if(VOXFUSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(VOXFUSE_FUZZ)
  # Coverage for libFuzzer in every object; UB aborts so that the fuzzer records it.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings for our own targets only.
add_library(voxfuse_warnings INTERFACE)
target_compile_options(voxfuse_warnings INTERFACE -Wall -Wextra -Wno-ignored-attributes)

# --- Kernels: every .cl / .h under kernels/ is embedded in a generated source table ---
file(GLOB_RECURSE VOXFUSE_KERNEL_FILES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.cl ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.h)
set(VOXFUSE_KERNEL_TABLE ${CMAKE_CURRENT_BINARY_DIR}/generated/kernel_table.cpp)
add_custom_command(
  OUTPUT ${VOXFUSE_KERNEL_TABLE}
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/kernels
          -DOUT=${VOXFUSE_KERNEL_TABLE} -DFILES="${VOXFUSE_KERNEL_FILES}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_kernels.cmake
  DEPENDS ${VOXFUSE_KERNEL_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_kernels.cmake
          ${CMAKE_CURRENT_SOURCE_DIR}/cmake/raw_chunks.cmake
  COMMENT "Embedding OpenCL kernels")

# --- The viewer's page (web/viewer.html), embedded like the kernels ---
set(VOXFUSE_WEB_PAGE ${CMAKE_CURRENT_BINARY_DIR}/generated/web_page.cpp)
add_custom_command(
  OUTPUT ${VOXFUSE_WEB_PAGE}
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/web/viewer.html -DOUT=${VOXFUSE_WEB_PAGE}
          -DNAME=web/viewer.html -DNAMESPACE=voxfuse::serve -DSYMBOL=kViewerPage
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_file.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/web/viewer.html ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_file.cmake
          ${CMAKE_CURRENT_SOURCE_DIR}/cmake/raw_chunks.cmake
  COMMENT "Embedding the viewer's page")
# HTTP for `voxfuse serve`: cpp-httplib (Debian's libcpp-httplib-dev). Debian builds it as a
# library with OpenSSL, zlib and Brotli support, and its pkg-config flags select the matching
# declarations in httplib.h.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# --- The library ---
file(GLOB_RECURSE VOXFUSE_LIB_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/host/core/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/host/io/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/host/study/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/host/classify/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/host/render/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/host/surfaces/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/host/slices/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/host/serve/*.cpp)
# OpenImageIO's side (host/io/image_module.hpp): a shared libvoxfuse loads it as the module
# libvoxfuse_images.so beside it on first use (OpenImageIO's ~260 libraries cost every process
# about 0.2 s to load), a static one has it linked in. So do the sanitizer and fuzzing builds:
# GCC 12's LeakSanitizer faults in its exit-time scan ("Tracer caught signal 11") now and then
# once OpenImageIO's libraries came in through dlopen.
set(VOXFUSE_IMAGE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/host/io/oiio/image_oiio.cpp)
list(REMOVE_ITEM VOXFUSE_LIB_SOURCES ${VOXFUSE_IMAGE_SOURCES})
set(VOXFUSE_IMAGE_MODULE OFF)
if(VOXFUSE_SHARED AND NOT VOXFUSE_SANITIZE AND NOT VOXFUSE_FUZZ)
  set(VOXFUSE_IMAGE_MODULE ON)
endif()
if(VOXFUSE_SHARED)
  set(_voxfuse_kind SHARED)
else()
  set(_voxfuse_kind STATIC)
endif()
if(VOXFUSE_IMAGE_MODULE)
  add_library(voxfuse_images MODULE ${VOXFUSE_IMAGE_SOURCES})
  set_target_properties(voxfuse_images PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
                                                  CXX_VISIBILITY_PRESET hidden)
  target_include_directories(voxfuse_images PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host)
  target_link_libraries(voxfuse_images PRIVATE voxfuse_warnings OpenImageIO::OpenImageIO)
else()
  list(APPEND VOXFUSE_LIB_SOURCES ${VOXFUSE_IMAGE_SOURCES})
endif()
add_library(voxfuse ${_voxfuse_kind} ${VOXFUSE_LIB_SOURCES} ${VOXFUSE_KERNEL_TABLE} ${VOXFUSE_WEB_PAGE})
add_library(voxfuse::voxfuse ALIAS voxfuse)
if(VOXFUSE_IMAGE_MODULE)
  add_dependencies(voxfuse voxfuse_images)  # whatever links libvoxfuse finds the module built
  target_compile_definitions(voxfuse PRIVATE VOXFUSE_IMAGE_MODULE=1)
  target_link_libraries(voxfuse PRIVATE ${CMAKE_DL_LIBS})
else()
  target_link_libraries(voxfuse PRIVATE OpenImageIO::OpenImageIO)
endif()
# Position-independent either way, so that a static libvoxfuse links into a Python module.
# Inline functions stay hidden in the shared library: its OpenCL C++ calls (built with
# exceptions) are never replaced by a user's copies built without them.
set_target_properties(voxfuse PROPERTIES POSITION_INDEPENDENT_CODE ON VISIBILITY_INLINES_HIDDEN ON
                                         VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
# In the build tree kernels/ is public for common/fusion_table.h (voxfuse/render.hpp's Fusion
# is generated from it); the install puts it under include/voxfuse/common/.
target_include_directories(voxfuse PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                          $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/kernels>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                   PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host
                                           ${LIBDEFLATE_INCLUDE_DIR} ${NIFTI_INCLUDE_DIR})
target_compile_definitions(voxfuse PUBLIC CL_TARGET_OPENCL_VERSION=120)
# The library's own code (and the in-tree CLI, tests and benchmarks) uses the OpenCL C++
# bindings with exceptions; voxfuse/cl.hpp leaves that choice to a user's code.
add_library(voxfuse_cl_exceptions INTERFACE)
target_compile_definitions(voxfuse_cl_exceptions INTERFACE CL_HPP_ENABLE_EXCEPTIONS)
target_link_libraries(voxfuse
  PUBLIC OpenCL::OpenCL
  PRIVATE $<BUILD_INTERFACE:voxfuse_warnings> $<BUILD_INTERFACE:voxfuse_cl_exceptions>
          nlohmann_json::nlohmann_json
          ${NIFTI2_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB Threads::Threads ${LIBDEFLATE_LIBRARY} m
          meshoptimizer::meshoptimizer PkgConfig::HTTPLIB gdcmMSFF)

# --- The command-line tool ---
file(GLOB VOXFUSE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/host/cli/*.cpp)
add_executable(voxfuse_cli ${VOXFUSE_CLI_SOURCES})
set_target_properties(voxfuse_cli PROPERTIES OUTPUT_NAME voxfuse
                                             RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_include_directories(voxfuse_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host)
target_link_libraries(voxfuse_cli PRIVATE voxfuse voxfuse_warnings voxfuse_cl_exceptions CLI11::CLI11)
set_target_properties(voxfuse_cli PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

include(cmake/install.cmake)

if(VOXFUSE_BUILD_TESTS OR VOXFUSE_BUILD_BENCH)
  add_subdirectory(bench/roofline)  # the roofline probes, for bench_roofline and its test
endif()
# The Python module is left out of sanitizer builds: an instrumented extension does not load
# into an uninstrumented interpreter.
if(VOXFUSE_PYTHON AND NOT VOXFUSE_SANITIZE AND NOT VOXFUSE_FUZZ)
  add_subdirectory(python)
endif()
if(VOXFUSE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VOXFUSE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(VOXFUSE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
