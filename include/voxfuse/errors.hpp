// Exceptions thrown by voxfuse: one base type whose what() is a single line fit for users.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

#include "voxfuse/cl.hpp"

namespace voxfuse {

/// Any voxfuse failure. what() is one line: it names the file or call and the problem.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// A failing OpenCL call: names the call and the symbolic code (CL_OUT_OF_RESOURCES).
class ClError : public Error {
 public:
  ClError(const std::string& call, int code, const std::string& context = "");
  int code() const { return code_; }
  const std::string& call() const { return call_; }

 private:
  std::string call_;
  int code_;
};

/// A program that failed to build: the kernel file, the options and the build log.
class BuildError : public Error {
 public:
  BuildError(const std::string& file, const std::string& options, const std::string& log);
  const std::string& log() const { return log_; }

 private:
  std::string log_;
};

/// Symbolic name of an OpenCL status code ("CL_INVALID_VALUE"); "CL_UNKNOWN_ERROR(-n)" else.
std::string cl_error_name(int code);

#ifdef CL_HPP_ENABLE_EXCEPTIONS
/// Runs f and turns a cl::Error escaping it into a ClError that names the call and the code.
/// context says what voxfuse was doing ("uploading volume", "kernel slices_colour").
/// (Only where opencl.hpp throws, i.e. CL_HPP_ENABLE_EXCEPTIONS is defined.)
template <class F>
decltype(auto) cl_guard(const std::string& context, F&& f) {
  try {
    return std::forward<F>(f)();
  } catch (const cl::Error& e) {
    throw ClError(e.what(), e.err(), context);
  }
}
#endif

/// Prints a one-line warning on stderr ("voxfuse: warning: ...").
void warn(const std::string& message);

}  // namespace voxfuse
