// The one place that configures and includes the OpenCL C++ bindings (opencl.hpp).
//
// Only the OpenCL versions get defaults here. Whether opencl.hpp throws cl::Error stays the
// including code's choice: the library itself is compiled with CL_HPP_ENABLE_EXCEPTIONS, and a
// program may include voxfuse's headers with or without it (voxfuse's own failures are
// voxfuse::Error exceptions either way).
#pragma once

#ifndef CL_HPP_TARGET_OPENCL_VERSION
#define CL_HPP_TARGET_OPENCL_VERSION 120
#endif
#ifndef CL_HPP_MINIMUM_OPENCL_VERSION
#define CL_HPP_MINIMUM_OPENCL_VERSION 120
#endif
#include <CL/opencl.hpp>
