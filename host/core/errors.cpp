// Error types and the OpenCL status-code names.
#include "voxfuse/errors.hpp"

#include <iostream>

namespace voxfuse {

std::string cl_error_name(int code) {
  switch (code) {
#define VF_CASE(name) \
  case name:          \
    return #name;
    VF_CASE(CL_SUCCESS)
    VF_CASE(CL_DEVICE_NOT_FOUND)
    VF_CASE(CL_DEVICE_NOT_AVAILABLE)
    VF_CASE(CL_COMPILER_NOT_AVAILABLE)
    VF_CASE(CL_MEM_OBJECT_ALLOCATION_FAILURE)
    VF_CASE(CL_OUT_OF_RESOURCES)
    VF_CASE(CL_OUT_OF_HOST_MEMORY)
    VF_CASE(CL_PROFILING_INFO_NOT_AVAILABLE)
    VF_CASE(CL_MEM_COPY_OVERLAP)
    VF_CASE(CL_IMAGE_FORMAT_MISMATCH)
    VF_CASE(CL_IMAGE_FORMAT_NOT_SUPPORTED)
    VF_CASE(CL_BUILD_PROGRAM_FAILURE)
    VF_CASE(CL_MAP_FAILURE)
    VF_CASE(CL_MISALIGNED_SUB_BUFFER_OFFSET)
    VF_CASE(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST)
    VF_CASE(CL_COMPILE_PROGRAM_FAILURE)
    VF_CASE(CL_LINKER_NOT_AVAILABLE)
    VF_CASE(CL_LINK_PROGRAM_FAILURE)
    VF_CASE(CL_DEVICE_PARTITION_FAILED)
    VF_CASE(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    VF_CASE(CL_INVALID_VALUE)
    VF_CASE(CL_INVALID_DEVICE_TYPE)
    VF_CASE(CL_INVALID_PLATFORM)
    VF_CASE(CL_INVALID_DEVICE)
    VF_CASE(CL_INVALID_CONTEXT)
    VF_CASE(CL_INVALID_QUEUE_PROPERTIES)
    VF_CASE(CL_INVALID_COMMAND_QUEUE)
    VF_CASE(CL_INVALID_HOST_PTR)
    VF_CASE(CL_INVALID_MEM_OBJECT)
    VF_CASE(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR)
    VF_CASE(CL_INVALID_IMAGE_SIZE)
    VF_CASE(CL_INVALID_SAMPLER)
    VF_CASE(CL_INVALID_BINARY)
    VF_CASE(CL_INVALID_BUILD_OPTIONS)
    VF_CASE(CL_INVALID_PROGRAM)
    VF_CASE(CL_INVALID_PROGRAM_EXECUTABLE)
    VF_CASE(CL_INVALID_KERNEL_NAME)
    VF_CASE(CL_INVALID_KERNEL_DEFINITION)
    VF_CASE(CL_INVALID_KERNEL)
    VF_CASE(CL_INVALID_ARG_INDEX)
    VF_CASE(CL_INVALID_ARG_VALUE)
    VF_CASE(CL_INVALID_ARG_SIZE)
    VF_CASE(CL_INVALID_KERNEL_ARGS)
    VF_CASE(CL_INVALID_WORK_DIMENSION)
    VF_CASE(CL_INVALID_WORK_GROUP_SIZE)
    VF_CASE(CL_INVALID_WORK_ITEM_SIZE)
    VF_CASE(CL_INVALID_GLOBAL_OFFSET)
    VF_CASE(CL_INVALID_EVENT_WAIT_LIST)
    VF_CASE(CL_INVALID_EVENT)
    VF_CASE(CL_INVALID_OPERATION)
    VF_CASE(CL_INVALID_GL_OBJECT)
    VF_CASE(CL_INVALID_BUFFER_SIZE)
    VF_CASE(CL_INVALID_MIP_LEVEL)
    VF_CASE(CL_INVALID_GLOBAL_WORK_SIZE)
    VF_CASE(CL_INVALID_PROPERTY)
    VF_CASE(CL_INVALID_IMAGE_DESCRIPTOR)
    VF_CASE(CL_INVALID_COMPILER_OPTIONS)
    VF_CASE(CL_INVALID_LINKER_OPTIONS)
    VF_CASE(CL_INVALID_DEVICE_PARTITION_COUNT)
#undef VF_CASE
    case -1001:  // from the ICD loader's cl_khr_icd extension
      return "CL_PLATFORM_NOT_FOUND_KHR";
    default:
      return "CL_UNKNOWN_ERROR(" + std::to_string(code) + ")";
  }
}

static std::string cl_message(const std::string& call, int code, const std::string& context) {
  std::string m = call + " failed: " + cl_error_name(code) + " (" + std::to_string(code) + ")";
  if (!context.empty()) m += " while " + context;
  return m;
}

ClError::ClError(const std::string& call, int code, const std::string& context)
    : Error(cl_message(call, code, context)), call_(call), code_(code) {}

// The log goes into what() after the first line so the CLI's one-line rule still holds for
// the summary while a developer sees the compiler's words.
static std::string build_message(const std::string& file, const std::string& options,
                                 const std::string& log) {
  std::string m =
      "kernels/" + file + ": OpenCL program build failed (options: \"" + options + "\")";
  if (!log.empty()) m += "\n--- build log ---\n" + log;
  return m;
}

BuildError::BuildError(const std::string& file, const std::string& options, const std::string& log)
    : Error(build_message(file, options, log)), log_(log) {}

void warn(const std::string& message) {
  std::cerr << "voxfuse: warning: " << message << "\n";
}

}  // namespace voxfuse
