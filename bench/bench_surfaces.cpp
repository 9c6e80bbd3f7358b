// bench/surfaces: marching-cubes extraction (kernels/mc_*.cl) against its scalar reference on
// the phantom's four tissues (132x119x155) and on a 256^3 sphere. Prints one JSON object.
// Usage: bench_surfaces [--reps N] [--ref-reps N]
#include <cstdio>
#include <string>

#include "bench_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;

namespace {

struct Case {
  std::string name;
  Grid grid;
  std::vector<float> values;
};

double cells_of(const Grid& g) {
  return double(g.dims[0] + 1) * double(g.dims[1] + 1) * double(g.dims[2] + 1);
}

// Times f reps times after one warm-up call; returns min/median seconds.
template <class F>
bench::Stats timed(int reps, F&& f) {
  f();
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const double t0 = bench::now_s();
    f();
    t.push_back(bench::now_s() - t0);
  }
  return bench::stats(t);
}

void print_stats(const char* key, const bench::Stats& s, const char* tail) {
  std::printf("      \"%s\": {\"min\": %.2f, \"median\": %.2f, \"n\": %d}%s\n", key, s.min * 1e3,
              s.median * 1e3, s.n, tail);
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 5, ref_reps = 3;
  CLI::App app{
      "Marching-cubes extraction on the device against its scalar reference (phantom "
      "tissues, a 256^3 sphere); prints JSON.",
      "bench_surfaces"};
  bench::add_count(app, "--reps", reps, "Timed device extractions per case");
  bench::add_count(app, "--ref-reps", ref_reps, "Timed reference extractions per case");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  // The scenes: the default phantom's tissues and a partial-volume sphere of radius 100.
  std::vector<Case> cases;
  const Phantom ph = make_phantom(PhantomParams{});
  for (int t = 1; t < kPhantomTissues; ++t)
    cases.push_back({std::string("phantom_") + phantom_tissue_name(t), ph.study.grid,
                     ph.fractions[t].to_float()});
  Grid sg;
  sg.dims = {256, 256, 256};
  cases.push_back(
      {"sphere_256", sg, implicit_fractions(sg, sphere_distance({127.3, 127.6, 127.1}, 100))});

  auto device = Device::open();
  MarchingCubes mc(device);
  std::printf("{\n  \"bench\": \"surfaces\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
              device->info().name.c_str(), device->info().driver_version.c_str());
  std::printf(
      "  \"iso\": 0.5,\n  \"units\": \"ms per extraction; Mcells/s over the padded grid\",\n");
  std::printf("  \"cases\": [\n");
  for (size_t c = 0; c < cases.size(); ++c) {
    const Case& k = cases[c];
    size_t tris = 0, verts = 0;
    // Host floats in, mesh out (upload and read-back included).
    const auto dev = timed(reps, [&] {
      const Mesh m = mc.extract(k.grid, k.values);
      tris = m.triangle_count();
      verts = m.vertex_count();
    });
    // Volume already on the device (as a classification leaves it): no upload.
    cl::Buffer buf = device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, k.values.size() * 4,
                                    "bench volume", const_cast<float*>(k.values.data()));
    const auto resident = timed(reps, [&] { mc.extract(k.grid, buf); });
    const auto st = mc.last_step_times();
    const auto ref = timed(ref_reps, [&] { marching_cubes_reference(k.grid, k.values); });
    const double mcells = cells_of(k.grid) * 1e-6;
    std::printf("    {\n      \"name\": \"%s\",\n      \"grid\": [%lld, %lld, %lld],\n",
                k.name.c_str(), (long long)k.grid.dims[0], (long long)k.grid.dims[1],
                (long long)k.grid.dims[2]);
    std::printf("      \"triangles\": %zu,\n      \"vertices\": %zu,\n", tris, verts);
    print_stats("device_ms", dev, ",");
    print_stats("device_resident_ms", resident, ",");
    print_stats("reference_ms", ref, ",");
    std::printf(
        "      \"device_steps_ms\": {\"cells\": %.2f, \"scan\": %.2f, \"vertices\": %.2f, "
        "\"triangles\": %.2f},\n",
        st.cells, st.scan, st.vertices, st.triangles);
    // Traffic model of the resident extraction (integer and table work, no float arithmetic
    // to speak of): per cell the 4-byte value read, the inside flag and the case written and
    // read back by the scan and the emit passes (8 B), plus the mesh written (float3
    // position + normal per vertex, 3 indices per triangle).
    const double bytes = cells_of(k.grid) * 8.0 + verts * 24.0 + tris * 12.0;
    std::printf("      \"resident_GB_per_s\": %.2f,\n", bytes / resident.median * 1e-9);
    std::printf("      \"device_Mcells_per_s\": %.1f,\n", mcells / dev.median);
    std::printf("      \"reference_Mcells_per_s\": %.1f,\n", mcells / ref.median);
    std::printf("      \"speedup_vs_reference\": %.2f\n    }%s\n", ref.median / dev.median,
                c + 1 < cases.size() ? "," : "");
  }
  std::printf("  ]\n}\n");
  return 0;
}
