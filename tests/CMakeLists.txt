# One GoogleTest executable per stage: tests/test_<stage>.cpp, all registered with CTest.
find_package(GTest REQUIRED)
include(GoogleTest)

# Real data lives beside the checkout (read-only in CI); tests skip when it is absent.
get_filename_component(VOXFUSE_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
set(VOXFUSE_DATA_DIR "${VOXFUSE_DATA_DIR}" CACHE PATH "Folder with the shared test data")

file(GLOB VOXFUSE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src IN LISTS VOXFUSE_TESTS)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
                                             ${PROJECT_SOURCE_DIR}/kernels ${PROJECT_SOURCE_DIR}/host)
  target_compile_definitions(${name} PRIVATE
    VOXFUSE_DATA_DIR="${VOXFUSE_DATA_DIR}"
    VOXFUSE_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
    VOXFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    VOXFUSE_CLI="$<TARGET_FILE:voxfuse_cli>")
  target_link_libraries(${name} PRIVATE voxfuse voxfuse_warnings voxfuse_cl_exceptions GTest::gtest_main)
  add_dependencies(${name} voxfuse_cli)
  if(name STREQUAL "test_serve")  # talks to the server through cpp-httplib's client
    target_link_libraries(${name} PRIVATE PkgConfig::HTTPLIB)
  endif()
  if(name STREQUAL "test_io")  # writes gzip files of its own through zlib
    target_link_libraries(${name} PRIVATE ZLIB::ZLIB)
    if(VOXFUSE_IMAGE_MODULE)  # the library loads OpenImageIO from its image module
      target_compile_definitions(${name} PRIVATE VOXFUSE_TEST_IMAGE_MODULE=1)
    endif()
  endif()
  if(name STREQUAL "test_roofline" OR name STREQUAL "test_kernel_build")
    target_link_libraries(${name} PRIVATE voxfuse_roofline)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_PREFIX "${name}."
                       PROPERTIES LABELS "cpu" ENVIRONMENT "VOXFUSE_DEVICE=${VOXFUSE_TEST_DEVICE}")
endforeach()

# The viewer (voxfuse serve) in a real headless Chromium; skipped (exit 77, with a message)
# without Debian's chromium, chromium-driver and python3-selenium (VOXFUSE_WITH_BROWSER=1
# scripts/install-deps.sh installs them; CI does). Screenshots go to the build tree.
add_test(NAME browser.viewer
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/browser/test_viewer.py
                 --voxfuse $<TARGET_FILE:voxfuse_cli> --out ${CMAKE_CURRENT_BINARY_DIR}/browser)
set_tests_properties(browser.viewer PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1500
                     LABELS "cpu;browser" ENVIRONMENT "VOXFUSE_DEVICE=${VOXFUSE_TEST_DEVICE}")

# Consumers of an installed voxfuse: tests/consumer built against `cmake --install` into a
# scratch prefix, once through find_package(voxfuse) and once through pkg-config. Not under
# the sanitizers: a plain consumer cannot link a library built with them.
set(_consumer_modes cmake pkgconfig)
if(VOXFUSE_SANITIZE)
  set(_consumer_modes "")
endif()
foreach(mode IN LISTS _consumer_modes)
  add_test(NAME consumer.${mode}
           COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DSOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer
                   -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_${mode} -DMODE=${mode}
                   -DCXX=${CMAKE_CXX_COMPILER} -DLIBDIR=${CMAKE_INSTALL_LIBDIR}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
  set_tests_properties(consumer.${mode} PROPERTIES LABELS "cpu;install" TIMEOUT 300
                       ENVIRONMENT "VOXFUSE_DEVICE=${VOXFUSE_TEST_DEVICE}")
endforeach()

# Every relative link and cited file path of README.md, bench/README.md and docs/*.md
# resolves (scripts/check_links.py; its --self-test feeds it known faults).
add_test(NAME docs.links COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check_links.py
                                 ${PROJECT_SOURCE_DIR})
add_test(NAME docs.links_selftest
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/check_links.py --self-test)
set_tests_properties(docs.links docs.links_selftest PROPERTIES LABELS "cpu;docs" TIMEOUT 60)

# The Python package (python/): each tests/python/test_*.py through pytest, against the
# module in the build tree and compared with the command; and `pip install .` into a fresh
# venv (label "pip"; skipped without PyPI; the first run builds the library once more).
if(TARGET voxfuse_python)
  file(GLOB VOXFUSE_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(src IN LISTS VOXFUSE_PY_TESTS)
    get_filename_component(name ${src} NAME_WE)
    add_test(NAME python.${name}
             COMMAND ${VOXFUSE_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/run_pytest.py ${src})
    set_tests_properties(python.${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900
      LABELS "cpu;python"
      ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;VOXFUSE_CLI=$<TARGET_FILE:voxfuse_cli>;VOXFUSE_DATA_DIR=${VOXFUSE_DATA_DIR};VOXFUSE_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp/python;VOXFUSE_DEVICE=${VOXFUSE_TEST_DEVICE}")
  endforeach()
  add_test(NAME python.pip_install
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/python/pip_install.sh ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/pip)
  set_tests_properties(python.pip_install PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 3600
    LABELS "python;pip" ENVIRONMENT "VOXFUSE_DEVICE=${VOXFUSE_TEST_DEVICE}")
endif()
