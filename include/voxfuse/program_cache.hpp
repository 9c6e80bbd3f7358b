// Two-level program cache: in memory per context, and on disk as program binaries keyed by
// a hash of platform, device, driver version, build options and the expanded source.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "voxfuse/cl.hpp"
#include "voxfuse/device.hpp"

namespace voxfuse {

/// Where a program came from on its last get(); for tests and the build-time report.
enum class ProgramSource { Memory, Disk, Compiled };

/// One program compiled from source: its kernel file, full build options and the
/// compiler's log (empty, or its warnings).
struct ProgramBuild {
  std::string name, options, log;
};

class ProgramCache {
 public:
  /// cache_dir "" means $VOXFUSE_CACHE_DIR, else $XDG_CACHE_HOME/voxfuse, else
  /// ~/.cache/voxfuse; "-" disables disk. A folder that takes no entries is one warning
  /// (naming it and VOXFUSE_CACHE_DIR), after which programs stay in memory only.
  ProgramCache(cl::Context context, cl::Device device, DeviceInfo info, std::string cache_dir = "");

  /// The built program for kernel_file (a name in the kernel table) with options.
  cl::Program get(const std::string& kernel_file, const std::string& options = "");
  /// Same for an explicit source text (used for generated kernels and tests).
  cl::Program get_source(const std::string& name, const std::string& source,
                         const std::string& options = "");

  ProgramSource last_source() const { return last_source_; }
  /// Every program this cache compiled from source, oldest first, with its build log (for
  /// tests: a clean kernel build logs no warnings).
  std::vector<ProgramBuild> builds();
  const std::string& directory() const { return dir_; }
  /// The disk path a (source, options) pair would be cached under.
  std::string entry_path(const std::string& source, const std::string& options) const;
  void clear_memory();

 private:
  cl::Program build_from_source(const std::string& name, const std::string& source,
                                const std::string& options);
  bool try_load_binary(const std::string& path, const std::string& key, const std::string& name,
                       const std::string& options, cl::Program* out);
  void store_binary(const std::string& path, const std::string& key, const cl::Program& p);
  std::string key_of(const std::string& source, const std::string& options) const;

  cl::Context context_;
  cl::Device device_;
  DeviceInfo info_;
  std::string dir_;
  std::map<std::string, cl::Program> memory_;
  std::mutex mutex_;
  ProgramSource last_source_ = ProgramSource::Compiled;
  bool store_failed_ = false;  ///< the disk folder refused an entry (warned once)
  std::vector<ProgramBuild> builds_;
};

/// The kernel source for a file under kernels/, with its #include "..." lines expanded.
/// Read from $VOXFUSE_KERNEL_DIR when set (development), else from the embedded table.
std::string kernel_source(const std::string& kernel_file);

/// Directory the disk cache uses by default.
std::string default_cache_dir();

}  // namespace voxfuse
