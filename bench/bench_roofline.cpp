// bench/roofline: this device's limits for the roofline chart, measured by
// bench/roofline/roofline.cl: memory bandwidth from a STREAM triad (a = b + s c, 12 bytes per
// float, arrays well past the last-level cache) and arithmetic peak from an FMA loop (8
// independent float16 chains per work item, 256 flops per item-iteration). Each figure is the best
// of --reps runs (the machine's limit, least disturbed by other load); the median is printed too.
// Usage: bench_roofline [--reps N] [--mfloats M] [--quick]   Prints one JSON object.
#include <cstdio>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "roofline.hpp"

using namespace voxfuse;

int main(int argc, char** argv) {
  int reps = 10;
  int mfloats = 16;  // 3 arrays x 64 MB
  bool quick = false;
  CLI::App app{
      "Measure this device's memory bandwidth (STREAM triad) and FMA peak for the "
      "roofline chart; prints JSON.",
      "bench_roofline"};
  auto* reps_opt =
      bench::add_count(app, "--reps", reps, "Timed runs of each probe (the best counts)");
  bench::add_count(app, "--mfloats", mfloats, "Length of each triad array in Mi floats", 4096);
  app.add_flag("--quick", quick, "5 runs of each probe (unless --reps is given)");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  if (quick && reps_opt->count() == 0) reps = 5;
  try {
    auto device = Device::open();
    RooflineProbes p(device);
    const size_t n = size_t(mfloats) * 1024 * 1024;
    std::vector<float> b(n, 1.0f), c(n, 2.0f);
    p.set_triad_inputs(b, c);
    p.run_triad(3.0f);  // warm-up: program build, first touch of the pages
    std::vector<double> tri;
    for (int r = 0; r < reps; ++r) tri.push_back(p.run_triad(3.0f));
    const auto ts = bench::stats(tri);
    const double bytes = kTriadBytesPerFloat * double(n);

    // Enough items for every core's vector loop, enough iterations to hide the launch.
    const size_t items = 16384;
    const int iterations = 4000;
    p.run_fma(items, 10, 0.999f, 0.001f);
    std::vector<double> fm;
    for (int r = 0; r < reps; ++r) fm.push_back(p.run_fma(items, iterations, 0.999f, 0.001f));
    const auto fs = bench::stats(fm);
    const double flops = roofline_fma_flops_per_item_iteration() * double(items) * iterations;

    std::printf("{\n  \"bench\": \"roofline\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
                device->info().name.c_str(), device->info().driver_version.c_str());
    std::printf("  \"compute_units\": %u,\n", device->info().compute_units);
    std::printf(
        "  \"triad\": {\"floats\": %zu, \"bytes_per_run\": %.0f, \"ms\": {\"min\": %.3f, "
        "\"median\": %.3f, \"n\": %d}, \"GB_per_s\": %.2f, \"GB_per_s_median\": %.2f},\n",
        n, bytes, ts.min * 1e3, ts.median * 1e3, ts.n, bytes / ts.min * 1e-9,
        bytes / ts.median * 1e-9);
    std::printf(
        "  \"fma\": {\"items\": %zu, \"iterations\": %d, \"flops_per_run\": %.0f, \"ms\": "
        "{\"min\": %.3f, \"median\": %.3f, \"n\": %d}, \"GFLOP_per_s\": %.2f, "
        "\"GFLOP_per_s_median\": %.2f},\n",
        items, iterations, flops, fs.min * 1e3, fs.median * 1e3, fs.n, flops / fs.min * 1e-9,
        flops / fs.median * 1e-9);
    std::printf("  \"ridge_flops_per_byte\": %.2f\n}\n", (flops / fs.min) / (bytes / ts.min));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_roofline: %s\n", e.what());
    return 1;
  }
  return 0;
}
