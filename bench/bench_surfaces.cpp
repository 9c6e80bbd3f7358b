// bench/surfaces: flying-edges marching cubes (kernels/flying_edges.cl) against its scalar
// reference and the classic cell-by-cell reference on the phantom's four tissues
// (132x119x155), a 256^3 sphere and SRI24's probability maps, and VTK's vtkFlyingEdges3D and
// vtkMarchingCubes on the same SRI24 maps in the same run (bench/peers/vtk_surfaces.py).
// The maps are `voxfuse classify` of SRI24's three channels within its tissue mask, written
// once into the build tree (bench_data/sri24_probs beside bin/). Prints one JSON object on
// stdout and a table of the SRI24 medians on stderr.
// Usage: bench_surfaces [--reps N] [--ref-reps N] [--no-sri24] [--no-vtk]
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "bench_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/study.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;

namespace {

namespace fs = std::filesystem;

struct Case {
  std::string name;
  Grid grid;
  std::vector<float> values;
  bool sri24 = false;
};

// SRI24's probability maps: classified once into the build tree (bench_data/sri24_probs beside
// bin/) by the voxfuse beside this bench, then read. Empty when SRI24 is absent.
std::string sri24_probs(const fs::path& bin) {
  const fs::path data = fs::path(VOXFUSE_BENCH_DATA) / "sri24";
  const fs::path out = bin.parent_path() / "bench_data" / "sri24_probs";
  if (!fs::exists(data / "spgr.nii.gz")) {
    std::fprintf(stderr, "bench_surfaces: %s not found, SRI24 cases skipped\n", data.c_str());
    return "";
  }
  if (!fs::exists(out / "prob_1.nii.gz")) {
    std::string cmd = "\"" + (bin / "voxfuse").string() + "\" -q classify";
    for (const char* c : {"spgr", "erly", "late"}) cmd += " \"" + (data / c).string() + ".nii.gz\"";
    cmd += " --mask \"" + (data / "tissues.nii.gz").string() + "\" -o \"" + out.string() + "\"";
    std::fprintf(stderr, "bench_surfaces: classifying SRI24 into %s\n", out.c_str());
    if (std::system((cmd + " > /dev/null").c_str()) != 0)
      throw Error("bench_surfaces: classifying SRI24 failed: " + cmd);
  }
  return out.string();
}

// The 1-minute load average (/proc/loadavg), recorded with the figures: VTK's threads slow
// down more than PoCL's under load.
double load_average() {
  double l = -1;
  if (FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
}

// VTK on the same maps (the peer prints one JSON object); null when it cannot run.
nlohmann::json run_vtk(const std::string& probs, int reps) {
  const std::string cmd = "/usr/bin/python3 \"" VOXFUSE_SOURCE_DIR
                          "/bench/peers/vtk_surfaces.py\" \"" +
                          probs + "\" --reps " + std::to_string(reps);
  std::string out;
  if (FILE* f = popen(cmd.c_str(), "r")) {
    char buf[4096];
    for (size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) out.append(buf, n);
    if (pclose(f) != 0) out.clear();
  }
  if (out.empty()) {
    std::fprintf(stderr, "bench_surfaces: the VTK peer failed (%s)\n", cmd.c_str());
    return nullptr;
  }
  return nlohmann::json::parse(out);
}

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
  bool no_sri24 = false, no_vtk = false;
  CLI::App app{
      "Flying-edges marching cubes on the device against its scalar references (phantom "
      "tissues, a 256^3 sphere, SRI24 probability maps) and VTK's vtkFlyingEdges3D and "
      "vtkMarchingCubes on the SRI24 maps; prints JSON.",
      "bench_surfaces"};
  bench::add_count(app, "--reps", reps, "Timed device (and VTK) extractions per case");
  bench::add_count(app, "--ref-reps", ref_reps, "Timed reference extractions per case");
  app.add_flag("--no-sri24", no_sri24, "Leave out the SRI24 probability maps");
  app.add_flag("--no-vtk", no_vtk, "Leave out the VTK peer");
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  const std::string probs =
      no_sri24 ? "" : sri24_probs(fs::canonical("/proc/self/exe").parent_path());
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
  if (!probs.empty())
    for (const std::string& path : probability_files(probs)) {
      const Volume v = read_volume(path);
      if (tissue_of(path) != "0")  // class 0: the background outside the mask
        cases.push_back({"sri24_prob_" + tissue_of(path), v.grid, v.to_float(), true});
    }
  // VTK runs before and after voxfuse's cases (the machine's load drifts): each map's VTK
  // figure is the faster of the two medians, the comparison that favours VTK.
  const bool with_vtk = !probs.empty() && !no_vtk;
  const nlohmann::json vtk_before = with_vtk ? run_vtk(probs, reps) : nlohmann::json();

  auto device = Device::open();
  MarchingCubes mc(device);
  std::printf("{\n  \"bench\": \"surfaces\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
              device->info().name.c_str(), device->info().driver_version.c_str());
  std::printf(
      "  \"iso\": 0.5,\n  \"units\": \"ms per extraction; Mcells/s over the padded grid\",\n");
  std::printf("  \"loadavg_start\": %.2f,\n", load_average());
  std::printf("  \"cases\": [\n");
  std::map<std::string, double> device_ms;  // SRI24 maps: median of host floats to mesh
  struct Row {
    std::string name;
    size_t triangles;
    double device, resident, reference, classic;  // medians, ms
  };
  std::vector<Row> rows;
  for (size_t c = 0; c < cases.size(); ++c) {
    const Case& k = cases[c];
    size_t tris = 0, verts = 0;
    // Host floats in, mesh out (upload and read-back included): what VTK's Update() does.
    const auto dev = timed(reps, [&] {
      const Mesh m = mc.extract(k.grid, k.values);
      tris = m.triangle_count();
      verts = m.vertex_count();
    });
    const auto st = mc.last_step_times();
    // Volume already on the device (as a classification leaves it): no upload.
    cl::Buffer buf = device->buffer(CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, k.values.size() * 4,
                                    "bench volume", const_cast<float*>(k.values.data()));
    const auto resident = timed(reps, [&] { mc.extract(k.grid, buf); });
    const auto ref = timed(ref_reps, [&] { marching_cubes_reference(k.grid, k.values); });
    const auto classic = timed(ref_reps, [&] { marching_cubes_classic(k.grid, k.values); });
    const double mcells = cells_of(k.grid) * 1e-6;
    std::printf("    {\n      \"name\": \"%s\",\n      \"grid\": [%lld, %lld, %lld],\n",
                k.name.c_str(), (long long)k.grid.dims[0], (long long)k.grid.dims[1],
                (long long)k.grid.dims[2]);
    std::printf("      \"triangles\": %zu,\n      \"vertices\": %zu,\n", tris, verts);
    print_stats("device_ms", dev, ",");
    print_stats("device_resident_ms", resident, ",");
    print_stats("reference_ms", ref, ",");
    print_stats("classic_reference_ms", classic, ",");
    std::printf(
        "      \"device_steps_ms\": {\"bits\": %.2f, \"counts\": %.2f, \"scan\": %.2f, "
        "\"emit\": %.2f, \"read_back\": %.2f},\n",
        st.bits, st.counts, st.scan, st.emit, st.read);
    if (k.sri24) device_ms[k.name] = dev.median * 1e3;
    // Traffic model of the resident extraction: per voxel the 4-byte value read once, plus
    // the mesh written (float3 position + normal per vertex, 3 indices per triangle).
    const double bytes = cells_of(k.grid) * 4.0 + verts * 24.0 + tris * 12.0;
    std::printf("      \"resident_GB_per_s\": %.2f,\n", bytes / resident.median * 1e-9);
    std::printf("      \"device_Mcells_per_s\": %.1f,\n", mcells / dev.median);
    std::printf("      \"reference_Mcells_per_s\": %.1f,\n", mcells / ref.median);
    std::printf("      \"speedup_vs_reference\": %.2f\n    }%s\n", ref.median / dev.median,
                c + 1 < cases.size() ? "," : "");
    rows.push_back({k.name, tris, dev.median * 1e3, resident.median * 1e3, ref.median * 1e3,
                    classic.median * 1e3});
  }
  std::printf("  ],\n");

  // VTK against the device on each SRI24 map.
  const nlohmann::json vtk_after = with_vtk ? run_vtk(probs, reps) : nlohmann::json();
  std::map<std::string, std::pair<double, double>> vtk_ms;  // case -> (flying edges, MC)
  std::printf("  \"vtk_runs\": [%s, %s],\n", vtk_before.dump().c_str(), vtk_after.dump().c_str());
  std::printf("  \"vs_vtk\": [");
  const char* sep = "";
  if (!vtk_before.is_null() && !vtk_after.is_null())
    for (size_t i = 0; i < vtk_before["maps"].size(); ++i) {
      const auto &a = vtk_before["maps"][i], &b = vtk_after["maps"][i];
      const std::string name = "sri24_" + a["name"].get<std::string>();
      auto best = [&](const char* f) {
        return std::min(a[f]["median_ms"].get<double>(), b[f]["median_ms"].get<double>());
      };
      vtk_ms[name] = {best("flying_edges"), best("marching_cubes")};
      if (!device_ms.count(name)) continue;
      std::printf(
          "%s\n    {\"case\": \"%s\", \"device_ms\": %.2f, \"vtk_flying_edges_ms\": %.2f, "
          "\"vtk_marching_cubes_ms\": %.2f, \"vtk_flying_edges_over_device\": %.2f}",
          sep, name.c_str(), device_ms[name], vtk_ms[name].first, vtk_ms[name].second,
          vtk_ms[name].first / device_ms[name]);
      sep = ",";
    }
  std::printf("\n  ],\n  \"loadavg_end\": %.2f\n}\n", load_average());

  std::fprintf(stderr,
               "bench_surfaces on %s: median ms per extraction (VTK: the faster of its runs "
               "before and after; -: not run)\n",
               device->info().name.c_str());
  std::fprintf(stderr, "%-18s %9s %9s %9s %9s %9s %9s %9s\n", "case", "triangles", "device",
               "resident", "reference", "classic", "vtkFE3D", "vtkMC");
  for (const Row& r : rows) {
    std::fprintf(stderr, "%-18s %9zu %9.2f %9.2f %9.2f %9.2f", r.name.c_str(), r.triangles,
                 r.device, r.resident, r.reference, r.classic);
    if (vtk_ms.count(r.name))
      std::fprintf(stderr, " %9.2f %9.2f\n", vtk_ms[r.name].first, vtk_ms[r.name].second);
    else
      std::fprintf(stderr, " %9s %9s\n", "-", "-");
  }
  return 0;
}
