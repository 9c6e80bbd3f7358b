// bench/phantom: time to build the built-in kidney phantom (fractions by supersampling,
// intensities, noise) at the default grid and supersampling levels. Prints one JSON object.
// Usage: bench_phantom [--reps N]
#include <cstdio>
#include <string>
#include <thread>

#include "bench_util.hpp"
#include "voxfuse/phantom.hpp"

using namespace voxfuse;

int main(int argc, char** argv) {
  int reps = 5;
  CLI::App app{"Time the built-in kidney phantom at supersampling 2, 4 and 8; prints JSON.",
               "bench_phantom"};
  bench::add_count(app, "--reps", reps, "Builds timed per supersampling level");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  std::printf("{\n  \"bench\": \"phantom\",\n  \"threads\": %u,\n  \"cases\": [\n",
              std::thread::hardware_concurrency());
  const int levels[] = {2, 4, 8};
  for (int li = 0; li < 3; ++li) {
    PhantomParams p;
    p.supersample = levels[li];
    std::vector<double> t;
    for (int r = 0; r < reps; ++r) {
      const double t0 = bench::now_s();
      const Phantom ph = make_phantom(p);
      t.push_back(bench::now_s() - t0);
    }
    const auto s = bench::stats(t);
    const double mvox = double(p.dims[0]) * p.dims[1] * p.dims[2] * 1e-6;
    std::printf(
        "    {\"dims\": [%lld, %lld, %lld], \"supersample\": %d, \"min_ms\": %.1f, "
        "\"median_ms\": %.1f, \"Mvoxel_per_s\": %.1f, \"n\": %d}%s\n",
        (long long)p.dims[0], (long long)p.dims[1], (long long)p.dims[2], p.supersample,
        s.min * 1e3, s.median * 1e3, mvox / s.median, s.n, li < 2 ? "," : "");
  }
  std::printf("  ]\n}\n");
  return 0;
}
