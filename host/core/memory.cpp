// Host memory available and the up-front check every stage makes (voxfuse/memory.hpp).
#include "voxfuse/memory.hpp"

#include <sys/resource.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

namespace {

std::string gib(double bytes) {
  char buf[32];
  const double g = bytes / (1024.0 * 1024.0 * 1024.0);
  if (g >= 0.1)
    std::snprintf(buf, sizeof buf, "%.1f GiB", g);
  else
    std::snprintf(buf, sizeof buf, "%.0f MiB", bytes / (1024.0 * 1024.0));
  return buf;
}

}  // namespace

uint64_t host_memory_available() {
  uint64_t avail = UINT64_MAX;
  std::ifstream in("/proc/meminfo");
  std::string key;
  uint64_t kb = 0;
  while (in >> key >> kb) {
    if (key == "MemAvailable:") {
      avail = kb * 1024;
      break;
    }
    in.ignore(256, '\n');
  }
  rlimit as{};
  if (getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY && as.rlim_cur < avail)
    avail = as.rlim_cur;
  if (const char* env = std::getenv("VOXFUSE_FAULT_HOST_MEMORY")) {
    const unsigned long long v = std::strtoull(env, nullptr, 10);
    if (v > 0 && v < avail) avail = v;
  }
  return avail;
}

void require_memory(const std::string& what, uint64_t host_bytes, uint64_t device_bytes,
                    const Device* device) {
  const uint64_t host = host_memory_available();
  // A CPU device (PoCL) allocates its buffers in host memory; a GPU's own memory is checked
  // buffer by buffer by Device::require_memory.
  const bool shared = device && device->info().type == "cpu";
  const uint64_t on_host = host_bytes + (shared ? device_bytes : 0);
  if (on_host <= host) return;
  std::string need = "needs about " + gib(double(on_host)) + " of host memory";
  if (shared && device_bytes > 0)
    need +=
        " (" + gib(double(device_bytes)) + " of it for " + device->info().name + ", a CPU device)";
  throw Error(what + ": " + need + "; " + gib(double(host)) + " available");
}

}  // namespace voxfuse
