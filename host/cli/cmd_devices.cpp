// `voxfuse devices`: every OpenCL platform and device with the limits that matter here.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "cli/commands.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::cli {

void add_devices(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand("devices", "List OpenCL devices and which one is chosen");
  cmd->callback([&g] {
    const auto devices = list_devices();
    // What was asked for: --device, else $VOXFUSE_DEVICE (as select_device_index reads it).
    std::string request = g.device;
    if (const char* env = std::getenv("VOXFUSE_DEVICE"); request.empty() && env) request = env;
    int chosen = -1;
    try {
      chosen = select_device_index(g.device, devices);
    } catch (const std::exception&) {
    }
    // A PoCL that cannot use its cache folder lists no device or builds no program: an error
    // when there is no device at all, else a warning under the listing.
    const std::string pocl_problem = pocl_cache_problem();
    if (devices.empty() && !pocl_problem.empty())
      throw Error("no OpenCL device found: " + pocl_problem);
    if (devices.empty()) std::printf("no OpenCL device found (install pocl-opencl-icd)\n");
    constexpr double MiB = 1024.0 * 1024.0;
    for (const auto& d : devices) {
      std::printf("[%d]%s %s\n", d.index, d.index == chosen ? " (chosen)" : "", d.name.c_str());
      std::printf("    platform        %s (%s)\n", d.platform.c_str(), d.platform_version.c_str());
      std::printf("    type            %s\n", d.type.c_str());
      std::printf("    driver          %s\n", d.driver_version.c_str());
      std::printf("    OpenCL C        %s\n", d.opencl_c_version.c_str());
      std::printf("    compute units   %u\n", d.compute_units);
      std::printf("    global memory   %.0f MiB\n", d.global_mem_bytes / MiB);
      std::printf("    max allocation  %.0f MiB\n", d.max_alloc_bytes / MiB);
      std::printf("    work group max  %zu\n", d.max_work_group_size);
      if (d.image_support)
        std::printf("    images          yes, 3D up to %zux%zux%zu\n", d.image3d_max[0],
                    d.image3d_max[1], d.image3d_max[2]);
      else
        std::printf("    images          no\n");
    }
    if (!pocl_problem.empty()) warn(pocl_problem);
    // A request that matches nothing fails after the listing, as opening the device would.
    if (!request.empty() && chosen < 0) select_device_index(g.device, devices);  // throws
  });
}

}  // namespace voxfuse::cli
