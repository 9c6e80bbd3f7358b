// bench/resample: resampling an SRI24-sized volume (240x240x155, 1 mm; the real spgr when
// ../shared/data/sri24 exists) onto a turned, finer grid with the device kernel
// (kernels/resample.cl; the whole call with upload and read-back, and the kernel alone)
// against its scalar reference, both interpolations. Prints JSON.
// Usage: bench_resample [--reps N] [--ref-reps N]
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "bench_util.hpp"
#include "voxfuse/affine.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/resample.hpp"

using namespace voxfuse;

int main(int argc, char** argv) {
  int reps = 5, ref_reps = 1;
  CLI::App app{
      "Resampling an SRI24-sized volume onto a turned 0.9 mm grid on the device against the "
      "scalar reference; prints JSON.",
      "bench_resample"};
  bench::add_count(app, "--reps", reps, "Timed device runs of each interpolation");
  bench::add_count(app, "--ref-reps", ref_reps, "Timed reference runs of each interpolation");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  const std::string sri = std::string(VOXFUSE_BENCH_DATA) + "/sri24/spgr.nii.gz";
  Volume src;
  std::string what = "synthetic";
  if (std::filesystem::exists(sri)) {
    src = read_volume(sri);
    what = "sri24/spgr.nii.gz";
  } else {
    Grid g;
    g.dims = {240, 240, 155};
    std::vector<float> v(size_t(g.voxels()));
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0, 1000);
    for (float& x : v) x = u(rng);
    src = Volume::from_float(g, v);
  }
  // The reference: 0.9 mm voxels over the same box, turned 12 degrees about z at its centre.
  Grid ref = src.grid;
  const double s = 0.9, a = 12 * M_PI / 180;
  for (int i = 0; i < 3; ++i) ref.dims[i] = int64_t(std::ceil(src.grid.dims[i] / s));
  const std::array<double, 3> c = src.grid.world(
      (src.grid.dims[0] - 1) / 2.0, (src.grid.dims[1] - 1) / 2.0, (src.grid.dims[2] - 1) / 2.0);
  const Affine turn = {
      std::cos(a), -std::sin(a), 0, 0, std::sin(a), std::cos(a), 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  Affine scale = affine_from_spacing({s, s, s});
  for (int i = 0; i < 3; ++i) scale[i * 4 + 3] = -s * (ref.dims[i] - 1) / 2.0;
  Affine to_c = affine_from_spacing({1, 1, 1});
  for (int i = 0; i < 3; ++i) to_c[i * 4 + 3] = c[i];
  ref.affine = affine_multiply(to_c, affine_multiply(turn, scale));
  ref.spacing = {s, s, s};
  auto device = Device::open();
  std::printf("{\n  \"bench\": \"resample\",\n  \"device\": \"%s\",\n  \"source\": \"%s\",\n",
              device->info().name.c_str(), what.c_str());
  std::printf("  \"source_grid\": [%lld, %lld, %lld],\n  \"reference_grid\": [%lld, %lld, %lld],\n",
              (long long)src.grid.dims[0], (long long)src.grid.dims[1], (long long)src.grid.dims[2],
              (long long)ref.dims[0], (long long)ref.dims[1], (long long)ref.dims[2]);
  const char* names[2] = {"trilinear", "sinc"};
  int idx = 0;
  for (Interpolation m : {Interpolation::Trilinear, Interpolation::Sinc}) {
    resample(*device, src, ref, m);  // warm-up: build and first launch
    std::vector<double> dt, kt, rt;
    for (int i = 0; i < reps; ++i) {
      const double t0 = bench::now_s();
      const Resampled r = resample(*device, src, ref, m);  // includes upload and read-back
      dt.push_back(bench::now_s() - t0);
      kt.push_back(r.kernel_ms * 1e-3);
    }
    for (int i = 0; i < ref_reps; ++i) {
      const double t0 = bench::now_s();
      resample_reference(src, ref, m);
      rt.push_back(bench::now_s() - t0);
    }
    const auto d = bench::stats(dt), k = bench::stats(kt), r = bench::stats(rt);
    std::printf(
        "  \"%s\": {\"device_ms\": {\"min\": %.1f, \"median\": %.1f, \"n\": %d}, "
        "\"kernel_ms\": {\"min\": %.1f, \"median\": %.1f}, "
        "\"reference_ms\": {\"min\": %.1f, \"median\": %.1f, \"n\": %d}, "
        "\"Mvoxels_per_s\": %.1f, \"speedup_vs_reference\": %.2f}%s\n",
        names[idx], d.min * 1e3, d.median * 1e3, d.n, k.min * 1e3, k.median * 1e3, r.min * 1e3,
        r.median * 1e3, r.n, double(ref.voxels()) / d.median * 1e-6, r.median / d.median,
        idx == 0 ? "," : "");
    ++idx;
  }
  std::printf("}\n");
  return 0;
}
