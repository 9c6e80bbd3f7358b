// OpenCL device discovery and selection, and the Device handle every stage works through.
#pragma once

#include <cstdint>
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
/// devices when nothing matches.
int select_device_index(const std::string& request, const std::vector<DeviceInfo>& devices);

class ProgramCache;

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

  /// One line: "name (platform, driver X)".
  std::string describe() const;

 private:
  Device() = default;
  DeviceInfo info_;
  cl::Device device_;
  cl::Context context_;
  cl::CommandQueue queue_;
  std::unique_ptr<ProgramCache> programs_;
};

}  // namespace voxfuse
