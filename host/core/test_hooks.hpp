// Fault injection for tests: hooks that make PoCL look like a device that refuses work
// groups or has little memory. Not part of the installed headers.
#pragma once

#include <cstddef>
#include <cstdint>

#include "voxfuse/device.hpp"

namespace voxfuse {

/// PoCL never refuses a work group: the next `count` launches through Device::launch /
/// launch_adaptive whose work group holds more than `above` items fail with `code`
/// (CL_OUT_OF_RESOURCES or CL_INVALID_WORK_GROUP_SIZE) before reaching the driver. A launch
/// with the driver's choice of group counts as the device's maximum size. count 0 switches it
/// off. $VOXFUSE_FAULT_LAUNCH="CODE:COUNT:ABOVE" (CODE as a number, e.g. -5:1000:1) sets the
/// same at the first launch of a process, for CLI tests.
void inject_launch_faults(int count, size_t above, int code);
/// Launches the injected faults failed so far.
int injected_launch_faults();

struct DeviceTestAccess {
  /// Pretends the device has these limits (0 keeps the real one). Also from
  /// $VOXFUSE_FAULT_MEMORY="MAX_ALLOC_BYTES:GLOBAL_BYTES" at Device::open.
  static void limit_memory(Device& d, uint64_t max_alloc_bytes, uint64_t global_mem_bytes) {
    if (max_alloc_bytes) d.info_.max_alloc_bytes = max_alloc_bytes;
    if (global_mem_bytes) d.info_.global_mem_bytes = global_mem_bytes;
  }
};

/// DeviceTestAccess::limit_memory.
inline void limit_memory(Device& d, uint64_t max_alloc_bytes, uint64_t global_mem_bytes) {
  DeviceTestAccess::limit_memory(d, max_alloc_bytes, global_mem_bytes);
}

}  // namespace voxfuse
