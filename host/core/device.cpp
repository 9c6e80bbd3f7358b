// Device discovery, selection (--device / $VOXFUSE_DEVICE) and the Device handle.
#include "voxfuse/device.hpp"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <sstream>

#include "voxfuse/errors.hpp"
#include "voxfuse/program_cache.hpp"

namespace voxfuse {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string type_of(cl_device_type t) {
  if (t & CL_DEVICE_TYPE_GPU) return "gpu";
  if (t & CL_DEVICE_TYPE_CPU) return "cpu";
  if (t & CL_DEVICE_TYPE_ACCELERATOR) return "accelerator";
  return "other";
}

// Strips the trailing NULs some drivers leave in info strings.
std::string clean(std::string s) {
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}

std::vector<std::pair<cl::Platform, cl::Device>> enumerate() {
  std::vector<cl::Platform> platforms;
  // The ICD loader reports "no platform" as an error code; that is an empty list, not a fault.
  cl_uint n = 0;
  cl_int err = clGetPlatformIDs(0, nullptr, &n);
  if (err == -1001 || n == 0) return {};
  if (err != CL_SUCCESS) throw ClError("clGetPlatformIDs", err, "listing platforms");
  cl_guard("listing platforms", [&] { cl::Platform::get(&platforms); });
  std::vector<std::pair<cl::Platform, cl::Device>> out;
  for (auto& p : platforms) {
    std::vector<cl::Device> devs;
    cl_int e = p.getDevices(CL_DEVICE_TYPE_ALL, &devs);
    if (e != CL_SUCCESS) continue;  // a platform without devices is skipped, not fatal
    for (auto& d : devs) out.emplace_back(p, d);
  }
  return out;
}

DeviceInfo info_of(const cl::Platform& p, const cl::Device& d, int index) {
  DeviceInfo i;
  i.index = index;
  i.platform = clean(p.getInfo<CL_PLATFORM_NAME>());
  i.platform_version = clean(p.getInfo<CL_PLATFORM_VERSION>());
  i.name = clean(d.getInfo<CL_DEVICE_NAME>());
  i.type = type_of(d.getInfo<CL_DEVICE_TYPE>());
  i.vendor = clean(d.getInfo<CL_DEVICE_VENDOR>());
  i.driver_version = clean(d.getInfo<CL_DRIVER_VERSION>());
  i.opencl_c_version = clean(d.getInfo<CL_DEVICE_OPENCL_C_VERSION>());
  i.compute_units = d.getInfo<CL_DEVICE_MAX_COMPUTE_UNITS>();
  i.global_mem_bytes = d.getInfo<CL_DEVICE_GLOBAL_MEM_SIZE>();
  i.max_alloc_bytes = d.getInfo<CL_DEVICE_MAX_MEM_ALLOC_SIZE>();
  i.max_work_group_size = d.getInfo<CL_DEVICE_MAX_WORK_GROUP_SIZE>();
  i.image_support = d.getInfo<CL_DEVICE_IMAGE_SUPPORT>() == CL_TRUE;
  if (i.image_support) {
    i.image3d_max[0] = d.getInfo<CL_DEVICE_IMAGE3D_MAX_WIDTH>();
    i.image3d_max[1] = d.getInfo<CL_DEVICE_IMAGE3D_MAX_HEIGHT>();
    i.image3d_max[2] = d.getInfo<CL_DEVICE_IMAGE3D_MAX_DEPTH>();
  }
  return i;
}

std::string device_list(const std::vector<DeviceInfo>& devices) {
  if (devices.empty()) return "none found (install pocl-opencl-icd for the CPU)";
  std::ostringstream s;
  for (size_t k = 0; k < devices.size(); ++k) {
    const auto& d = devices[k];
    s << (k ? "; " : "") << "[" << d.index << "] " << d.name << " (" << d.platform << ", " << d.type
      << ")";
  }
  return s.str();
}

bool is_pocl(const DeviceInfo& d) {
  return lower(d.platform).find("portable") != std::string::npos ||
         lower(d.platform).find("pocl") != std::string::npos;
}

}  // namespace

std::vector<DeviceInfo> list_devices() {
  return cl_guard("describing devices", [] {
    std::vector<DeviceInfo> out;
    auto all = enumerate();
    for (size_t k = 0; k < all.size(); ++k)
      out.push_back(info_of(all[k].first, all[k].second, static_cast<int>(k)));
    return out;
  });
}

int select_device_index(const std::string& request_in, const std::vector<DeviceInfo>& devices) {
  std::string request = request_in;
  if (request.empty()) {
    const char* env = std::getenv("VOXFUSE_DEVICE");
    if (env && *env) request = env;
  }
  if (devices.empty())
    throw Error("no OpenCL device found: install pocl-opencl-icd (CPU) or a GPU driver's ICD");
  if (request.empty()) {
    // Default: the first GPU, else the PoCL CPU device, else any CPU, else the first device.
    for (const auto& d : devices)
      if (d.type == "gpu") return d.index;
    for (const auto& d : devices)
      if (d.type == "cpu" && is_pocl(d)) return d.index;
    for (const auto& d : devices)
      if (d.type == "cpu") return d.index;
    return devices.front().index;
  }
  const std::string want = lower(request);
  const bool numeric = !want.empty() && std::all_of(want.begin(), want.end(), ::isdigit);
  if (numeric) {
    const long k = std::strtol(want.c_str(), nullptr, 10);
    if (k >= 0 && k < static_cast<long>(devices.size())) return static_cast<int>(k);
  } else if (want == "cpu" || want == "gpu" || want == "accelerator") {
    for (const auto& d : devices)
      if (d.type == want) return d.index;
  } else {
    for (const auto& d : devices)
      // The platform version counts too: PoCL's platform is "Portable Computing Language",
      // its version string says "PoCL", and users type "pocl".
      if (lower(d.name).find(want) != std::string::npos ||
          lower(d.platform).find(want) != std::string::npos ||
          lower(d.platform_version).find(want) != std::string::npos)
        return d.index;
  }
  throw Error("no OpenCL device matches \"" + request + "\"; devices: " + device_list(devices));
}

std::shared_ptr<Device> Device::open(const std::string& request) {
  return cl_guard("opening the OpenCL device", [&] {
    auto all = enumerate();
    std::vector<DeviceInfo> infos;
    for (size_t k = 0; k < all.size(); ++k)
      infos.push_back(info_of(all[k].first, all[k].second, static_cast<int>(k)));
    const int k = select_device_index(request, infos);
    std::shared_ptr<Device> d(new Device());
    d->info_ = infos[k];
    d->device_ = all[k].second;
    d->context_ = cl::Context(d->device_);
    d->queue_ = cl::CommandQueue(d->context_, d->device_, CL_QUEUE_PROFILING_ENABLE);
    d->programs_ = std::make_unique<ProgramCache>(d->context_, d->device_, d->info_);
    return d;
  });
}

Device::~Device() = default;

cl::Kernel Device::kernel(const std::string& kernel_file, const std::string& entry,
                          const std::string& options) {
  cl::Program p = programs_->get(kernel_file, options);
  return cl_guard("creating kernel " + entry + " from kernels/" + kernel_file,
                  [&] { return cl::Kernel(p, entry.c_str()); });
}

cl::Buffer Device::buffer(cl_mem_flags flags, size_t bytes, const std::string& what, void* host) {
  constexpr double MiB = 1024.0 * 1024.0;
  if (bytes > info_.max_alloc_bytes) {
    std::ostringstream s;
    s.precision(1);
    s << std::fixed << what << " needs " << bytes / MiB << " MiB in one buffer but " << info_.name
      << " allows at most " << info_.max_alloc_bytes / MiB << " MiB per allocation";
    throw Error(s.str());
  }
  // OpenCL forbids zero-sized buffers; an empty stage still gets a valid (tiny) handle.
  // A small one (under 16 bytes) cannot take the caller's pointer for its larger size, so
  // its contents are written after allocation instead of being dropped.
  const size_t n = std::max<size_t>(bytes, 16);
  const bool copy_after =
      host && n != bytes && bytes > 0 && (flags & (CL_MEM_COPY_HOST_PTR | CL_MEM_USE_HOST_PTR));
  if (host && n != bytes) flags &= ~(CL_MEM_COPY_HOST_PTR | CL_MEM_USE_HOST_PTR);
  return cl_guard("allocating " + what, [&] {
    cl::Buffer b(context_, flags, n, n == bytes ? host : nullptr);
    if (copy_after) queue_.enqueueWriteBuffer(b, CL_TRUE, 0, bytes, host);
    return b;
  });
}

std::string Device::describe() const {
  return info_.name + " (" + info_.platform + ", driver " + info_.driver_version + ")";
}

}  // namespace voxfuse
