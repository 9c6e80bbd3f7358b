# The Python package voxfuse: the extension module voxfuse._voxfuse (pybind11, linking the
# voxfuse library) and the package's Python files, laid out as an importable package in
# ${CMAKE_BINARY_DIR}/python (PYTHONPATH for the tests), and installed by scikit-build-core
# (pyproject.toml) as the component "python".
set(PYBIND11_FINDPYTHON ON)
# Debian's interpreter (with its NumPy and nibabel) unless one is named, as scikit-build-core
# does for the interpreter it builds for.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.6 CONFIG REQUIRED)
set(VOXFUSE_PYTHON_EXECUTABLE ${Python_EXECUTABLE} CACHE INTERNAL "The interpreter the module is built for")

# The module is a shared object: the static library it links must be position-independent.
set_target_properties(voxfuse PROPERTIES POSITION_INDEPENDENT_CODE ON)

set(VOXFUSE_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
pybind11_add_module(voxfuse_python MODULE
  src/core.cpp src/classify.cpp src/render.cpp src/surfaces.cpp)
set_target_properties(voxfuse_python PROPERTIES
  OUTPUT_NAME _voxfuse
  LIBRARY_OUTPUT_DIRECTORY ${VOXFUSE_PYTHON_DIR}/voxfuse)
# core/limits.hpp: the same option ranges (and messages) as the command's.
target_include_directories(voxfuse_python PRIVATE ${PROJECT_SOURCE_DIR}/host)
target_link_libraries(voxfuse_python PRIVATE voxfuse voxfuse_warnings voxfuse_cl_exceptions)

# The package's Python files beside the module, copied whenever they change.
file(GLOB VOXFUSE_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/voxfuse/*.py)
set(_py_copies "")
foreach(f IN LISTS VOXFUSE_PY_FILES)
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${VOXFUSE_PYTHON_DIR}/voxfuse/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${VOXFUSE_PYTHON_DIR}/voxfuse/${name}
                     DEPENDS ${f})
  list(APPEND _py_copies ${VOXFUSE_PYTHON_DIR}/voxfuse/${name})
endforeach()
add_custom_target(voxfuse_python_files ALL DEPENDS ${_py_copies})
add_dependencies(voxfuse_python voxfuse_python_files)

install(TARGETS voxfuse_python LIBRARY DESTINATION voxfuse COMPONENT python)
install(FILES ${VOXFUSE_PY_FILES} DESTINATION voxfuse COMPONENT python)
