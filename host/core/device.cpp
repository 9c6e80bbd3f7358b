// Device discovery, selection (--device / $VOXFUSE_DEVICE) and the Device handle.
#include "voxfuse/device.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <system_error>

#include "core/test_hooks.hpp"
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

// PoCL takes a set but empty $POCL_CACHE_DIR as its cache folder "" and aborts the process on
// an assertion inside the first clGetPlatformIDs. Empty means unset here, as the XDG rules say
// for $XDG_CACHE_HOME: the variable is dropped once, before the first OpenCL call, and PoCL
// uses its default folder.
void drop_empty_pocl_cache_dir() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (const char* dir = std::getenv("POCL_CACHE_DIR"); dir && !*dir) ::unsetenv("POCL_CACHE_DIR");
  });
}

std::vector<std::pair<cl::Platform, cl::Device>> enumerate() {
  drop_empty_pocl_cache_dir();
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

// ---- launch fault injection (tests) ----
struct LaunchFaults {
  std::mutex m;
  bool env_read = false;
  int count = 0, failed = 0;
  size_t above = 0;
  int code = 0;
};

LaunchFaults& faults() {
  static LaunchFaults f;
  return f;
}

// True (and the code) when an injected fault takes this launch of a group of `items`.
bool take_fault(size_t items, cl_int* code) {
  LaunchFaults& f = faults();
  std::lock_guard<std::mutex> lock(f.m);
  if (!f.env_read) {
    f.env_read = true;
    const char* env = std::getenv("VOXFUSE_FAULT_LAUNCH");
    long long c = 0, n = 0, a = 0;
    if (env && std::sscanf(env, "%lld:%lld:%lld", &c, &n, &a) == 3) {
      f.code = int(c), f.count = int(n), f.above = size_t(a);
    }
  }
  if (f.count <= 0 || items <= f.above) return false;
  --f.count;
  ++f.failed;
  *code = f.code;
  return true;
}

bool refused_group(cl_int code) {
  return code == CL_OUT_OF_RESOURCES || code == CL_INVALID_WORK_GROUP_SIZE;
}

size_t items_of(const cl::NDRange& r) {
  size_t n = 1;
  for (cl_uint d = 0; d < r.dimensions(); ++d) n *= r.get()[d];
  return n;
}

std::string range_text(const cl::NDRange& r) {
  if (r.dimensions() == 0) return "driver's choice";
  std::string s;
  for (cl_uint d = 0; d < r.dimensions(); ++d) s += (d ? "x" : "") + std::to_string(r.get()[d]);
  return s;
}

// The next group after a refusal: each side halved (kept a divisor of global), from the
// driver's choice a power-of-two group of at most 64 items.
cl::NDRange smaller_group(const cl::NDRange& global, const cl::NDRange& local) {
  size_t g[3] = {1, 1, 1};
  const cl_uint dims = global.dimensions();
  for (cl_uint d = 0; d < dims; ++d) {
    size_t want = local.dimensions() ? local.get()[d] / 2 : (dims == 1 ? 64 : dims == 2 ? 8 : 4);
    while (want > 1 && global.get()[d] % want) want /= 2;
    g[d] = std::max<size_t>(want, 1);
  }
  return dims == 1   ? cl::NDRange(g[0])
         : dims == 2 ? cl::NDRange(g[0], g[1])
                     : cl::NDRange(g[0], g[1], g[2]);
}

std::string mib(uint64_t bytes) {
  if (bytes < (1u << 20) / 10) return std::to_string(bytes) + " bytes";
  std::ostringstream s;
  s.precision(1);
  s << std::fixed << bytes / (1024.0 * 1024.0) << " MiB";
  return s.str();
}

bool is_pocl(const DeviceInfo& d) {
  return lower(d.platform).find("portable") != std::string::npos ||
         lower(d.platform).find("pocl") != std::string::npos;
}

// Whether a PoCL platform is installed, devices or not (PoCL keeps its platform when its
// cache folder fails, and lists no device on it).
bool pocl_platform_present() {
  drop_empty_pocl_cache_dir();
  try {
    cl_uint n = 0;
    if (clGetPlatformIDs(0, nullptr, &n) != CL_SUCCESS || n == 0) return false;
    std::vector<cl::Platform> platforms;
    cl::Platform::get(&platforms);
    for (auto& p : platforms) {
      DeviceInfo d;
      d.platform = clean(p.getInfo<CL_PLATFORM_NAME>());
      if (is_pocl(d)) return true;
    }
  } catch (const std::exception&) {
  }
  return false;
}

// "" when files can be created in the folder dir, else why not (errno's text).
std::string cannot_create_in(const std::filesystem::path& dir) {
  std::string probe = (dir / ".voxfuse-probe-XXXXXX").string();
  const int fd = ::mkstemp(probe.data());
  if (fd < 0) return std::error_code(errno, std::generic_category()).message();
  ::close(fd);
  ::unlink(probe.c_str());
  return "";
}

// Where pocl_cache_folder() came from, for the message.
std::string pocl_cache_origin() {
  if (const char* dir = std::getenv("POCL_CACHE_DIR"); dir && *dir) return "from $POCL_CACHE_DIR";
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return "from $XDG_CACHE_HOME";
  if (std::getenv("HOME")) return "from $HOME";
  return "PoCL's default";
}

}  // namespace

std::string pocl_cache_folder() {
  if (const char* dir = std::getenv("POCL_CACHE_DIR"); dir && *dir) return dir;
  const char* on = std::getenv("POCL_KERNEL_CACHE");  // when set, on if it starts with "1"
  const std::string leaf = !on || on[0] == '1' ? "pocl/kcache" : "pocl/uncached";
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/" + leaf;
  if (const char* h = std::getenv("HOME")) return std::string(h) + "/.cache/" + leaf;
  return "/tmp/" + leaf;
}

std::string pocl_cache_problem() {
  namespace fs = std::filesystem;
  const std::string folder = pocl_cache_folder();
  if (folder.empty() || !pocl_platform_present()) return "";
  const std::string named = folder + " (" + pocl_cache_origin() + ")";
  const std::string advice = "; set POCL_CACHE_DIR to a writable folder";
  std::error_code ec;
  const fs::path dir = fs::absolute(folder, ec);
  if (ec) return "";
  const fs::file_status st = fs::status(dir, ec);
  if (fs::exists(st)) {
    if (!fs::is_directory(st)) return "PoCL's cache folder " + named + " is not a folder" + advice;
    const std::string why = cannot_create_in(dir);
    if (why.empty()) return "";
    return "PoCL's cache folder " + named + " is not writable (" + why + ")" + advice;
  }
  // PoCL creates it with its parents: the nearest existing ancestor must be a writable folder.
  for (fs::path up = dir.parent_path(); !up.empty(); up = up.parent_path()) {
    const fs::file_status a = fs::status(up, ec);
    if (fs::exists(a)) {
      std::string why = !fs::is_directory(a) ? up.string() + " is not a folder" : "";
      if (why.empty()) {
        why = cannot_create_in(up);
        if (!why.empty()) why = "cannot create in " + up.string() + ": " + why;
      }
      if (why.empty()) return "";
      return "PoCL cannot create its cache folder " + named + ": " + why + advice;
    }
    if (up == up.root_path()) break;
  }
  return "";
}

void inject_launch_faults(int count, size_t above, int code) {
  LaunchFaults& f = faults();
  std::lock_guard<std::mutex> lock(f.m);
  f.env_read = true;  // the setter wins over the environment
  f.count = count, f.above = above, f.code = code, f.failed = 0;
}

int injected_launch_faults() {
  LaunchFaults& f = faults();
  std::lock_guard<std::mutex> lock(f.m);
  return f.failed;
}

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
  if (devices.empty()) {
    // PoCL lists no device when it cannot create its cache folder: say so, not "install".
    const std::string why = pocl_cache_problem();
    throw Error("no OpenCL device found: " +
                (why.empty() ? "install pocl-opencl-icd (CPU) or a GPU driver's ICD" : why));
  }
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
  std::string why;  // PoCL's devices are missing when its cache folder fails
  if (std::none_of(devices.begin(), devices.end(), is_pocl)) why = pocl_cache_problem();
  throw Error("no OpenCL device matches \"" + request + "\"; devices: " + device_list(devices) +
              (why.empty() ? "" : "; " + why));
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
    unsigned long long alloc = 0, global = 0;
    if (const char* env = std::getenv("VOXFUSE_FAULT_MEMORY"))
      if (std::sscanf(env, "%llu:%llu", &alloc, &global) == 2) limit_memory(*d, alloc, global);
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

cl::NDRange Device::launch(cl::Kernel& k, const cl::NDRange& global, const cl::NDRange& local,
                           const std::string& what, cl::Event* event) {
  cl::NDRange l = local;
  std::string tried;
  for (;;) {
    const size_t items = l.dimensions() ? items_of(l) : info_.max_work_group_size;
    cl_int code = CL_SUCCESS;
    if (take_fault(items, &code)) {
      if (!refused_group(code)) throw ClError("clEnqueueNDRangeKernel (injected)", code, what);
    } else {
      try {
        queue_.enqueueNDRangeKernel(k, cl::NullRange, global, l, nullptr, event);
        return l;
      } catch (const cl::Error& e) {
        code = e.err();
        if (!refused_group(code)) throw ClError(e.what(), code, what);
      }
    }
    tried += (tried.empty() ? "" : ", ") + range_text(l);
    if (l.dimensions() && items <= 1)
      throw Error(what + ": " + info_.name + " refused every work-group size (" + tried +
                  "; last " + cl_error_name(code) + ") for global size " + range_text(global));
    const cl::NDRange next = smaller_group(global, l);
    if (tried.find(',') == std::string::npos)
      warn(what + ": work group " + range_text(l) + " refused (" + cl_error_name(code) +
           "); retrying with smaller groups");
    l = next;
  }
}

size_t Device::launch_adaptive(size_t group, const std::string& what,
                               const std::function<void(size_t)>& enqueue, size_t min_group) {
  std::string tried;
  for (;;) {
    cl_int code = CL_SUCCESS;
    if (take_fault(group, &code)) {
      if (!refused_group(code)) throw ClError("clEnqueueNDRangeKernel (injected)", code, what);
    } else {
      try {
        enqueue(group);
        return group;
      } catch (const cl::Error& e) {
        code = e.err();
        if (!refused_group(code)) throw ClError(e.what(), code, what);
      } catch (const ClError& e) {
        code = e.code();
        if (!refused_group(code)) throw;
      }
    }
    tried += (tried.empty() ? "" : ", ") + std::to_string(group);
    if (group <= std::max<size_t>(min_group, 1))
      throw Error(what + ": " + info_.name + " refused " +
                  (min_group > 1 ? "the work group of " + tried + " items that the kernel needs"
                                 : "every work-group size (" + tried + ")") +
                  " (" + cl_error_name(code) + ")");
    if (tried.find(',') == std::string::npos)
      warn(what + ": work group " + std::to_string(group) + " refused (" + cl_error_name(code) +
           "); retrying with smaller groups");
    group /= 2;
  }
}

void Device::require_memory(const std::string& what,
                            const std::vector<std::pair<std::string, uint64_t>>& buffers) const {
  uint64_t total = 0;
  for (const auto& [name, bytes] : buffers) {
    total += bytes;
    if (bytes > info_.max_alloc_bytes)
      throw Error(what + ": " + name + " needs " + mib(bytes) + " in one buffer but " + info_.name +
                  " allows at most " + mib(info_.max_alloc_bytes) + " per allocation");
  }
  if (total > info_.global_mem_bytes)
    throw Error(what + ": needs " + mib(total) + " of device memory in " +
                std::to_string(buffers.size()) + " buffers but " + info_.name + " has " +
                mib(info_.global_mem_bytes));
}

std::string Device::describe() const {
  return info_.name + " (" + info_.platform + ", driver " + info_.driver_version + ")";
}

}  // namespace voxfuse
