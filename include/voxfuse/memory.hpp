// Memory a job needs, checked before it allocates: each stage estimates its host and device
// bytes from the sizes it will work on (make_phantom, classify, VolumeRenderer, marching
// cubes, the readers) and refuses up front, with both sizes, what does not fit, instead of
// being killed by the kernel for memory half-way.
#pragma once

#include <cstdint>
#include <string>

namespace voxfuse {

class Device;

/// Bytes the host can still give this process: MemAvailable of /proc/meminfo (or the
/// address-space limit when lower); $VOXFUSE_FAULT_HOST_MEMORY=BYTES pretends less (tests).
uint64_t host_memory_available();

/// Throws Error "WHAT: needs about 41.2 GiB of host memory; 21.9 GiB available" when the
/// estimate does not fit; on a CPU device, whose buffers live in host memory, its
/// device_bytes count too (a GPU's memory is Device::require_memory's to check).
void require_memory(const std::string& what, uint64_t host_bytes, uint64_t device_bytes = 0,
                    const Device* device = nullptr);

}  // namespace voxfuse
