// Program cache: memory per context, then disk binaries keyed by platform, device, driver,
// options and source. A corrupt or stale entry is rebuilt with a warning, never used.
#include "voxfuse/program_cache.hpp"

#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "voxfuse/errors.hpp"

namespace fs = std::filesystem;

namespace voxfuse {
namespace {

constexpr char kMagic[] = "VOXFUSE-PROGRAM-CACHE-1\n";
// Options every program gets: the language version the kernels are written in.
constexpr char kBaseOptions[] = "-cl-std=CL1.2";

uint64_t fnv1a(const std::string& s, uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

std::string hex(uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

// 128 bits from two independent FNV-1a passes: collisions are not a practical concern here.
std::string digest(const std::string& s) {
  return hex(fnv1a(s)) + hex(fnv1a(s, fnv1a("voxfuse")));
}

bool read_exact(std::ifstream& in, void* p, size_t n) {
  return static_cast<bool>(in.read(static_cast<char*>(p), static_cast<std::streamsize>(n)));
}

std::string full_options(const std::string& options) {
  return options.empty() ? kBaseOptions : std::string(kBaseOptions) + " " + options;
}

// PoCL builds every program in its cache folder and fails with an empty log when it cannot
// write there: for a PoCL device, that cause replaces the bare build failure.
void throw_if_pocl_cannot_build(const DeviceInfo& info, const std::string& name) {
  std::string platform = info.platform;
  for (auto& c : platform) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (platform.find("portable") == std::string::npos && platform.find("pocl") == std::string::npos)
    return;
  const std::string why = pocl_cache_problem();
  if (!why.empty()) throw Error("kernels/" + name + ": cannot build: " + why);
}

}  // namespace

std::string default_cache_dir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::string(x) + "/voxfuse";
  if (const char* h = std::getenv("HOME"); h && *h) return std::string(h) + "/.cache/voxfuse";
  return "";
}

ProgramCache::ProgramCache(cl::Context context, cl::Device device, DeviceInfo info,
                           std::string cache_dir)
    : context_(std::move(context)), device_(std::move(device)), info_(std::move(info)) {
  if (cache_dir.empty()) {
    const char* env = std::getenv("VOXFUSE_CACHE_DIR");
    cache_dir = env && *env ? env : default_cache_dir();
  }
  dir_ = cache_dir == "-" ? "" : cache_dir;
}

// Everything that decides whether a binary is valid, except the source (hashed separately).
std::string ProgramCache::key_of(const std::string& source, const std::string& options) const {
  std::ostringstream k;
  k << "platform=" << info_.platform << "\nplatform_version=" << info_.platform_version
    << "\ndevice=" << info_.name << "\nvendor=" << info_.vendor
    << "\ndriver=" << info_.driver_version << "\noptions=" << full_options(options)
    << "\nsource=" << digest(source) << "\n";
  return k.str();
}

std::string ProgramCache::entry_path(const std::string& source, const std::string& options) const {
  if (dir_.empty()) return "";
  return dir_ + "/" + digest(key_of(source, options)) + ".bin";
}

std::vector<ProgramBuild> ProgramCache::builds() {
  std::lock_guard<std::mutex> lock(mutex_);
  return builds_;
}

void ProgramCache::clear_memory() {
  std::lock_guard<std::mutex> lock(mutex_);
  memory_.clear();
}

cl::Program ProgramCache::get(const std::string& kernel_file, const std::string& options) {
  return get_source(kernel_file, kernel_source(kernel_file), options);
}

cl::Program ProgramCache::get_source(const std::string& name, const std::string& source,
                                     const std::string& options) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string key = key_of(source, options);
  if (auto it = memory_.find(key); it != memory_.end()) {
    last_source_ = ProgramSource::Memory;
    return it->second;
  }
  cl::Program program;
  const std::string path = entry_path(source, options);
  if (!path.empty() && try_load_binary(path, key, name, options, &program)) {
    last_source_ = ProgramSource::Disk;
  } else {
    program = build_from_source(name, source, options);
    last_source_ = ProgramSource::Compiled;
    if (!path.empty()) store_binary(path, key, program);
  }
  memory_[key] = program;
  return program;
}

cl::Program ProgramCache::build_from_source(const std::string& name, const std::string& source,
                                            const std::string& options) {
  const std::string opts = full_options(options);
  cl::Program program =
      cl_guard("creating program kernels/" + name, [&] { return cl::Program(context_, source); });
  try {
    program.build(std::vector<cl::Device>{device_}, opts.c_str());
  } catch (const cl::Error& e) {
    std::string log;
    try {
      log = program.getBuildInfo<CL_PROGRAM_BUILD_LOG>(device_);
    } catch (...) {
    }
    throw_if_pocl_cannot_build(info_, name);
    if (e.err() == CL_BUILD_PROGRAM_FAILURE || e.err() == CL_INVALID_BUILD_OPTIONS)
      throw BuildError(name, opts, log);
    throw ClError(e.what(), e.err(), "building kernels/" + name);
  }
  std::string log;
  try {
    log = program.getBuildInfo<CL_PROGRAM_BUILD_LOG>(device_);
  } catch (const cl::Error&) {
    // A driver that keeps no log of a successful build: nothing to report.
  }
  builds_.push_back({name, opts, log});
  return program;
}

// Format: magic, key length + key, payload length, payload FNV-1a, payload bytes.
bool ProgramCache::try_load_binary(const std::string& path, const std::string& key,
                                   const std::string& name, const std::string& options,
                                   cl::Program* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;  // not cached yet: the ordinary cold path, no warning
  auto reject = [&](const std::string& why) {
    warn("program cache entry " + path + " for kernels/" + name + " is " + why + "; rebuilding it");
    return false;
  };
  char magic[sizeof kMagic - 1];
  if (!read_exact(in, magic, sizeof magic) || std::memcmp(magic, kMagic, sizeof magic) != 0)
    return reject("corrupt (bad header)");
  uint64_t key_len = 0, size = 0, sum = 0;
  if (!read_exact(in, &key_len, 8) || key_len > (1u << 20)) return reject("corrupt (bad key)");
  std::string stored(key_len, '\0');
  if (!read_exact(in, stored.data(), key_len)) return reject("corrupt (truncated key)");
  if (stored != key) return reject("stale (built for another driver, device or source)");
  if (!read_exact(in, &size, 8) || !read_exact(in, &sum, 8) || size > (1ull << 31))
    return reject("corrupt (bad size)");
  std::string payload(size, '\0');
  if (!read_exact(in, payload.data(), size)) return reject("corrupt (truncated binary)");
  if (fnv1a(payload) != sum) return reject("corrupt (checksum mismatch)");
  try {
    cl::Program::Binaries bins{std::vector<unsigned char>(payload.begin(), payload.end())};
    std::vector<cl_int> status;
    cl::Program p(context_, std::vector<cl::Device>{device_}, bins, &status);
    p.build(std::vector<cl::Device>{device_}, full_options(options).c_str());
    *out = p;
    return true;
  } catch (const cl::Error& e) {
    throw_if_pocl_cannot_build(info_, name);
    return reject(std::string("unusable (") + e.what() + ": " + cl_error_name(e.err()) + ")");
  }
}

void ProgramCache::store_binary(const std::string& path, const std::string& key,
                                const cl::Program& p) {
  if (store_failed_) return;  // warned once already: the folder takes no entries
  // The first failure says which folder and what to do; later programs skip the disk.
  auto give_up = [&](const std::string& why) {
    store_failed_ = true;
    warn("program cache folder " + dir_ + " is not writable (" + why +
         "), so kernels are compiled in every run; set VOXFUSE_CACHE_DIR to a writable folder, "
         "or to - to keep the cache in memory only");
  };
  std::string payload;
  try {
    auto bins = p.getInfo<CL_PROGRAM_BINARIES>();
    if (bins.empty() || bins[0].empty()) return;  // driver offers no binaries: memory only
    payload.assign(bins[0].begin(), bins[0].end());
  } catch (const std::exception& e) {
    warn("cannot read the binary of a built program for the cache: " + std::string(e.what()));
    return;
  }
  std::error_code ec;
  if (fs::exists(dir_, ec)) {
    if (!fs::is_directory(dir_, ec)) return give_up("it is a file, not a folder");
  } else if (fs::create_directories(dir_, ec), ec) {
    return give_up(ec.message());
  }
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    errno = 0;
    std::ofstream o(tmp, std::ios::binary | std::ios::trunc);
    if (!o) {
      const int err = errno;
      return give_up(err ? std::error_code(err, std::generic_category()).message()
                         : "cannot create " + tmp);
    }
    const uint64_t key_len = key.size(), size = payload.size(), sum = fnv1a(payload);
    o.write(kMagic, sizeof kMagic - 1);
    o.write(reinterpret_cast<const char*>(&key_len), 8);
    o.write(key.data(), static_cast<std::streamsize>(key.size()));
    o.write(reinterpret_cast<const char*>(&size), 8);
    o.write(reinterpret_cast<const char*>(&sum), 8);
    o.write(payload.data(), static_cast<std::streamsize>(payload.size()));
    o.close();
    if (!o) {
      fs::remove(tmp, ec);
      return give_up("writing " + tmp + " failed");
    }
  }
  fs::rename(tmp, path, ec);  // atomic: a reader never sees half an entry
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    give_up(why);
  }
}

}  // namespace voxfuse
