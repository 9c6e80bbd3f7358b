// write_atomically: every output file is written under a temporary name beside its target and
// renamed into place only once complete, so a failure never leaves a half-written file.
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"

namespace voxfuse {

namespace fs = std::filesystem;

namespace {

// The extension to keep: ".nii.gz" style double suffixes for compressed files (the writers
// pick their format from it), else the last suffix, else none.
std::string kept_extension(const std::string& name) {
  size_t dot = name.rfind('.');
  if (dot == std::string::npos || dot == 0) return "";
  if (io_detail::ends_with(name, ".gz") && dot > 0) {
    size_t prev = name.rfind('.', dot - 1);
    if (prev != std::string::npos && prev > 0) return name.substr(prev);
  }
  return name.substr(dot);
}

// Test hook: $VOXFUSE_FAULT_WRITE=N makes the N-th atomic write of the process (from 1) fail
// after its writer has produced the temporary file, as a full disk or a dying process would.
bool injected_write_failure() {
  static const long nth = [] {
    const char* env = std::getenv("VOXFUSE_FAULT_WRITE");
    return env ? std::strtol(env, nullptr, 10) : 0L;
  }();
  static std::atomic<long> calls{0};
  return nth > 0 && ++calls == nth;
}

}  // namespace

void write_atomically(const std::string& path,
                      const std::function<void(const std::string&)>& write) {
  static std::atomic<unsigned> counter{0};
  // Fail early, with the target's name, on a folder that is missing or a target that is one.
  const fs::path target(path);
  fs::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw Error(path + ": folder " + dir.string() + " does not exist");
  if (fs::is_directory(target, ec)) throw Error(path + ": is a folder, not a file");

  // A hidden name in the same folder (so rename stays on one file system), unique per
  // process and call, ending in the target's extension.
  const std::string name = target.filename().string();
  const std::string ext = kept_extension(name);
  const std::string stem = name.substr(0, name.size() - ext.size());
  const fs::path tmp = dir / ("." + stem + ".tmp" + std::to_string(::getpid()) + "_" +
                              std::to_string(counter++) + ext);

  // Run the writer; any exception removes the partial temporary and propagates unchanged.
  try {
    write(tmp.string());
    if (injected_write_failure())
      throw Error(path + ": write failed (injected by VOXFUSE_FAULT_WRITE)");
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  if (!fs::exists(tmp, ec)) throw Error(path + ": the writer produced no file");
  // rename() within one folder replaces the target in one step (POSIX), never half of it.
  fs::rename(tmp, target, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw Error(path + ": cannot move the finished file into place: " + ec.message());
  }
}

}  // namespace voxfuse
