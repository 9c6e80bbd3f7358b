// Finds the table of host/io/image_module.hpp: with VOXFUSE_IMAGE_MODULE (a shared libvoxfuse,
// neither sanitized nor fuzzing), from the module libvoxfuse_images.so in libvoxfuse's own
// folder, loaded once, on first use; otherwise the table linked in.
#include "io/image_module.hpp"

#include "voxfuse/errors.hpp"

#if VOXFUSE_IMAGE_MODULE
#include <dlfcn.h>

#include <mutex>
#endif

namespace voxfuse::image_module {

#if VOXFUSE_IMAGE_MODULE
namespace {

// The module's path: libvoxfuse_images.so beside the file that holds this function.
std::string module_path() {
  Dl_info info{};
  std::string dir;
  if (dladdr(reinterpret_cast<void*>(&module_path), &info) != 0 && info.dli_fname) {
    dir = info.dli_fname;
    const size_t slash = dir.rfind('/');
    dir = slash == std::string::npos ? std::string() : dir.substr(0, slash + 1);
  }
  return dir + "libvoxfuse_images.so";
}

const Api* load(std::string& error) {
  const std::string path = module_path();
  // RTLD_LOCAL: OpenImageIO's symbols stay out of the process's global scope.
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* why = dlerror();
    // dlerror names the file
    error = std::string("cannot load voxfuse's image module: ") + (why ? why : path.c_str());
    return nullptr;
  }
  using Entry = const Api* (*)();
  auto entry = reinterpret_cast<Entry>(dlsym(handle, "voxfuse_image_module"));
  const Api* api = entry ? entry() : nullptr;
  if (!api || api->abi != kAbi) {
    error = path + ": not this build's image module (no voxfuse_image_module of ABI " +
            std::to_string(kAbi) + ")";
    return nullptr;
  }
  return api;  // the handle stays open for the process's life
}

}  // namespace

const Api& api() {
  static std::once_flag once;
  static const Api* table = nullptr;
  static std::string error;
  std::call_once(once, [] { table = load(error); });
  if (!table) throw Error(error);
  return *table;
}
#else
const Api& api() {
  return *voxfuse_image_module();
}
#endif

}  // namespace voxfuse::image_module
