// bench/slices: throughput of the slice-colouring kernel (kernels/slices.cl) against its
// scalar C++ reference, on a phantom-sized volume. Prints one JSON object.
// Usage: bench_slices [--reps N] [--props K]
#include <cstdio>
#include <random>
#include <string>

#include "bench_util.hpp"
#include "common/slices_shared.h"
#include "voxfuse/device.hpp"
#include "voxfuse/slices.hpp"

using namespace voxfuse;

int main(int argc, char** argv) {
  int reps = 20, K = 5;
  CLI::App app{
      "Throughput of the slice-colouring kernel against its scalar reference on a "
      "phantom-sized volume; prints JSON.",
      "bench_slices"};
  bench::add_count(app, "--reps", reps, "Timed renders of each of the three mid slices");
  bench::add_count(app, "--props", K, "Property volumes coloured", VF_SLICES_MAX_PROPS);
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  Grid g;
  g.dims = {132, 119, 155};
  g.spacing = {0.65, 0.65, 0.8};
  g.affine = affine_from_spacing(g.spacing);
  std::vector<float> planar(static_cast<size_t>(g.voxels()) * K);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& v : planar) v = u(rng);
  SliceStyle style;
  for (int k = 0; k < K; ++k) {
    style.colours.push_back({u(rng), u(rng), u(rng)});
    style.windows.push_back({0, 1});
  }
  auto device = Device::open();
  SliceRenderer r(device, g, planar, K);
  const Axis axes[3] = {Axis::Axial, Axis::Coronal, Axis::Sagittal};
  r.render(style, mid_slice(g, Axis::Axial));  // warm-up: build and first launch
  std::vector<double> dev_t, ref_t;
  long pixels = 0;
  for (int i = 0; i < reps; ++i) {
    for (Axis a : axes) {
      const double t0 = bench::now_s();
      const Image img = r.render(style, mid_slice(g, a));  // includes the read-back
      dev_t.push_back(bench::now_s() - t0);
      if (i == 0) pixels += static_cast<long>(img.width) * img.height;
    }
  }
  for (int i = 0; i < std::max(1, reps / 5); ++i)
    for (Axis a : axes) {
      const double t0 = bench::now_s();
      render_slice_reference(g, planar, K, style, mid_slice(g, a));
      ref_t.push_back(bench::now_s() - t0);
    }
  const auto d = bench::stats(dev_t), s = bench::stats(ref_t);
  const double px_per_slice = pixels / 3.0;
  std::printf("{\n  \"bench\": \"slices\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
              device->info().name.c_str(), device->info().driver_version.c_str());
  std::printf("  \"grid\": [%lld, %lld, %lld],\n  \"properties\": %d,\n", (long long)g.dims[0],
              (long long)g.dims[1], (long long)g.dims[2], K);
  std::printf("  \"pixels_per_slice\": %.0f,\n", px_per_slice);
  std::printf("  \"device_ms\": {\"min\": %.3f, \"median\": %.3f, \"n\": %d},\n", d.min * 1e3,
              d.median * 1e3, d.n);
  std::printf("  \"reference_ms\": {\"min\": %.3f, \"median\": %.3f, \"n\": %d},\n", s.min * 1e3,
              s.median * 1e3, s.n);
  std::printf("  \"device_Msamples_per_s\": %.1f,\n", px_per_slice * K / d.median * 1e-6);
  // Coarse traffic / flop model (as the ray caster's in bench_render): per pixel and property
  // the 8 trilinear corners (4 B each, most of them cache hits) and 7 lerps, the window weight
  // and the colour sum; plus the float4 written. Times include the read-back.
  const double bytes = px_per_slice * (K * 8 * 4.0 + 16), flops = px_per_slice * K * 23.0;
  std::printf("  \"model\": {\"bytes_per_slice\": %.0f, \"flop_per_slice\": %.0f},\n", bytes,
              flops);
  std::printf("  \"GB_per_s\": %.2f,\n  \"GFLOP_per_s\": %.2f,\n", bytes / d.median * 1e-9,
              flops / d.median * 1e-9);
  std::printf("  \"speedup_vs_reference\": %.2f\n}\n", s.median / d.median);
  return 0;
}
