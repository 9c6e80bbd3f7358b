// OpenCL device discovery and selection, and the Device handle every stage works through.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "voxfuse/cl.hpp"

namespace voxfuse {

/// What `voxfuse devices` prints for one device.
struct DeviceInfo {
  int index = 0;  ///< global index over all platforms, in enumeration order
  std::string platform;
  std::string platform_version;
  std::string name;
  std::string type;  ///< "cpu", "gpu", "accelerator" or "other"
  std::string vendor;
  std::string driver_version;
  std::string opencl_c_version;
  unsigned compute_units = 0;
  uint64_t global_mem_bytes = 0;
  uint64_t max_alloc_bytes = 0;
  size_t max_work_group_size = 0;
  bool image_support = false;
  size_t image3d_max[3] = {0, 0, 0};
};

/// Every device of every platform, in a stable order.
std::vector<DeviceInfo> list_devices();

/// Index into list_devices() for a request: "" (default: first GPU, else first CPU, else the
/// first device), a number, "cpu", "gpu", or a case-insensitive substring of platform or
/// device name. The empty request also honours $VOXFUSE_DEVICE. Throws Error listing the
/// devices when nothing matches, or saying why there is none (see pocl_cache_problem).
int select_device_index(const std::string& request, const std::vector<DeviceInfo>& devices);

/// The folder PoCL keeps its kernel cache in and builds every program in, as PoCL 3 picks
/// it: $POCL_CACHE_DIR, else $XDG_CACHE_HOME/pocl/kcache, else $HOME/.cache/pocl/kcache, else
/// /tmp/pocl/kcache ("uncached" for "kcache" when $POCL_KERNEL_CACHE is off).
std::string pocl_cache_folder();

/// Why PoCL cannot work, when a PoCL platform is installed and its cache folder cannot be
/// created (PoCL then lists no device) or is not writable (PoCL then builds no program):
/// one line naming the folder and saying to set POCL_CACHE_DIR to a writable folder. ""
/// when the folder is usable or no PoCL platform is installed.
std::string pocl_cache_problem();

class ProgramCache;

struct DeviceTestAccess;  // the test hooks (host/core/test_hooks.hpp)

/// A chosen device with its context, in-order queue and program cache.
class Device {
 public:
  /// Opens the device picked by select_device_index(request, list_devices()).
  static std::shared_ptr<Device> open(const std::string& request = "");
  ~Device();

  const DeviceInfo& info() const { return info_; }
  cl::Context& context() { return context_; }
  cl::CommandQueue& queue() { return queue_; }
  cl::Device& device() { return device_; }
  ProgramCache& programs() { return *programs_; }

  /// Builds (or fetches from the cache) kernel_file with options and returns its kernel.
  cl::Kernel kernel(const std::string& kernel_file, const std::string& entry,
                    const std::string& options = "");

  /// Allocates a device buffer, refusing sizes beyond the device's limits with a clear error.
  cl::Buffer buffer(cl_mem_flags flags, size_t bytes, const std::string& what,
                    void* host = nullptr);

  /// Enqueues k over `global` with work group `local` (NullRange: the driver's choice). When
  /// the device refuses the group (CL_OUT_OF_RESOURCES or CL_INVALID_WORK_GROUP_SIZE), retries
  /// with the group halved in every dimension (global stays a multiple of it) down to one
  /// item, warning once, then throws Error naming `what` and the sizes tried. Other codes
  /// throw ClError at once. Returns the group that ran. Kernels whose group size is compiled
  /// in (reqd_work_group_size) use launch_adaptive instead.
  cl::NDRange launch(cl::Kernel& k, const cl::NDRange& global, const cl::NDRange& local,
                     const std::string& what, cl::Event* event = nullptr);
  /// For kernels built for one group size: enqueue(group) (re)builds whatever depends on the
  /// group and enqueues; on a refused group it is called again with group / 2, down to
  /// min_group (1; a kernel that cannot change its size passes group), then Error as
  /// launch(). Returns the group that ran.
  size_t launch_adaptive(size_t group, const std::string& what,
                         const std::function<void(size_t group)>& enqueue, size_t min_group = 1);

  /// Refuses a stage before any of its allocations when one of its buffers exceeds the
  /// device's largest allocation or all of them its global memory: Error naming `what`,
  /// the sizes in MiB and the device. buffers: (name, bytes).
  void require_memory(const std::string& what,
                      const std::vector<std::pair<std::string, uint64_t>>& buffers) const;
  /// One line: "name (platform, driver X)".
  std::string describe() const;

 private:
  friend struct DeviceTestAccess;
  Device() = default;
  DeviceInfo info_;
  cl::Device device_;
  cl::Context context_;
  cl::CommandQueue queue_;
  std::unique_ptr<ProgramCache> programs_;
};

}  // namespace voxfuse
