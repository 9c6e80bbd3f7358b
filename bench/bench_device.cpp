// bench/device: program build time on this device, cold and through each cache level.
// Every measurement runs in a fresh child process (as a real `voxfuse` run would), with
// POCL_CACHE_DIR and VOXFUSE_CACHE_DIR pointed at folders that are empty or already filled.
// Prints one JSON object. Usage: bench_device [--reps N]
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "bench_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/program_cache.hpp"
#include "voxfuse/slices.hpp"

namespace fs = std::filesystem;
using namespace voxfuse;

namespace {

// Child: open the device, build slices.cl and run its kernel once on a tiny volume (PoCL
// finishes code generation at the first launch, so the launch belongs in the figure).
int child() {
  const double t0 = bench::now_s();
  auto d = Device::open();
  const double t1 = bench::now_s();
  Grid g;
  g.dims = {8, 8, 8};
  SliceRenderer r(d, g, std::vector<float>(512, 0.5f), 1);
  r.render(SliceStyle{{{1, 1, 1}}, {{0, 1}}}, mid_slice(g, Axis::Axial));
  const double t2 = bench::now_s();
  d->programs().get("slices.cl");
  const double t3 = bench::now_s();
  std::printf("%.6f %.6f %.6f\n", t1 - t0, t2 - t1, t3 - t2);
  return 0;
}

struct Run {
  double open = 0, build = 0, memory = 0;
};

Run run_child(const std::string& self, const std::string& vf_dir, const std::string& pocl_dir) {
  const std::string cmd =
      "VOXFUSE_CACHE_DIR='" + vf_dir + "' POCL_CACHE_DIR='" + pocl_dir + "' '" + self + "' --child";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  Run r;
  if (!pipe || std::fscanf(pipe.get(), "%lf %lf %lf", &r.open, &r.build, &r.memory) != 3)
    std::fprintf(stderr, "bench_device: child failed: %s\n", cmd.c_str());
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 5;
  bool is_child = false;
  CLI::App app{
      "Time program builds (slices.cl, build and first launch) cold and through each cache "
      "level, each in a fresh child process; prints JSON.",
      "bench_device"};
  bench::add_count(app, "--reps", reps, "Children per cache level");
  app.add_flag("--child", is_child, "One measurement (run by the bench itself)")->group("");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  if (is_child) return child();
  const std::string self = fs::canonical("/proc/self/exe").string();
  const fs::path root = fs::temp_directory_path() / ("voxfuse-bench-" + std::to_string(getpid()));
  std::vector<double> cold, vf_disk, both_warm, memory, open;
  for (int r = 0; r < reps; ++r) {
    const std::string vf = (root / ("vf" + std::to_string(r))).string();
    const std::string pocl = (root / ("pocl" + std::to_string(r))).string();
    const std::string pocl_fresh = (root / ("pocl-fresh" + std::to_string(r))).string();
    Run c = run_child(self, vf, pocl);        // both caches empty
    Run d = run_child(self, vf, pocl_fresh);  // voxfuse binary cache only
    Run w = run_child(self, vf, pocl);        // voxfuse and PoCL caches warm
    cold.push_back(c.build);
    vf_disk.push_back(d.build);
    both_warm.push_back(w.build);
    memory.push_back(w.memory);
    open.push_back(c.open);
  }
  fs::remove_all(root);
  auto d = Device::open();
  auto js = [](const char* name, const bench::Stats& s, bool last = false, int indent = 4) {
    std::printf("%*s\"%s\": {\"min_ms\": %.2f, \"median_ms\": %.2f, \"n\": %d}%s\n", indent, "",
                name, s.min * 1e3, s.median * 1e3, s.n, last ? "" : ",");
  };
  std::printf("{\n  \"bench\": \"device\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
              d->info().name.c_str(), d->info().driver_version.c_str());
  std::printf("  \"kernel\": \"slices.cl\",\n  \"build_and_first_launch\": {\n");
  js("cold", bench::stats(cold));
  js("voxfuse_disk_cache", bench::stats(vf_disk));
  js("voxfuse_and_pocl_cache", bench::stats(both_warm));
  js("memory_cache", bench::stats(memory), true);
  std::printf("  },\n");
  js("device_open", bench::stats(open), true, 2);
  std::printf("}\n");
  return 0;
}
