// bench/render: ms per frame and Msamples/s of the ray caster (kernels/raycast.cl) at 512²,
// with and without early termination, on the kidney phantom's tissue fractions (the first
// paper's modes) and, when ../shared/data/sri24 exists, on SRI24: one scalar volume (the
// scene bench/peers/vtk_raycast.py renders with VTK) and the three channels with every
// fusion method; and the iso-surface mode on the phantom's kidney surfaces ("phantom-iso")
// at 512² and 1024² (the first paper's Fig. 5 scene; it reports > 24 fps on a GPU). Each
// case's ms is the median wall time of a frame (render + read-back), fps = 1000 / median.
// Prints one JSON object.
// Usage: bench_render [--reps N] [--size W] [--quick] [--main-only] [--data DIR] [--only CASE]
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "bench_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/study.hpp"

using namespace voxfuse;

namespace {

struct Options {
  int reps = 3, size = 512;
  bool quick = false;
  bool ablations = true;  ///< --main-only: skip the no-termination / no-skipping reruns
  std::string data = VOXFUSE_BENCH_DATA;
  std::string only;  ///< run only the cases of this name
};

// Times `reps` frames after one warm-up (program build and first launch) and prints a case.
void run_case(VolumeRenderer& r, RenderSettings st, const std::string& name, const Grid& g,
              const Options& o, bool& first) {
  if (!o.only.empty() && o.only != name) return;
  r.render(st);
  std::vector<double> ms;
  long long samples = 0;
  for (int i = 0; i < o.reps; ++i) {
    st.camera.azimuth_deg += 7;  // a new view each frame, as an orbiting user would
    const double t0 = bench::now_s();
    r.render(st);
    ms.push_back((bench::now_s() - t0) * 1e3);
    samples += r.last_stats().samples;
  }
  const auto s = bench::stats(ms);
  const double msamples = samples / double(o.reps) * 1e-6;
  std::printf(
      "%s    {\"name\": \"%s\", \"fusion\": \"%s\", \"grid\": [%lld, %lld, %lld], "
      "\"size\": [%d, %d], \"step_vox\": %.2f, \"shading\": %s, \"early_termination\": %s, "
      "\"empty_space_skipping\": %s, "
      "\"ms\": {\"min\": %.1f, \"median\": %.1f, \"n\": %d}, \"fps\": %.1f, "
      "\"Msamples\": %.2f, \"Msamples_per_s\": %.1f}",
      first ? "" : ",\n", name.c_str(), fusion_name(st.fusion), (long long)g.dims[0],
      (long long)g.dims[1], (long long)g.dims[2], st.width, st.height, st.step_vox,
      st.shading ? "true" : "false", st.term_alpha <= 1 ? "true" : "false",
      st.skip_empty ? "true" : "false", s.min, s.median, s.n, 1e3 / s.median, msamples,
      msamples / (s.median * 1e-3));
  std::fflush(stdout);
  first = false;
}

// The same case without early termination, then without empty-space skipping.
void ablations(VolumeRenderer& r, RenderSettings st, const std::string& name, const Grid& g,
               const Options& o, bool& first) {
  if (!o.ablations) return;
  st.term_alpha = 2;
  run_case(r, st, name, g, o, first);
  st.term_alpha = 0.99f;
  st.skip_empty = false;
  run_case(r, st, name, g, o, first);
}

// Planar floats of several volumes.
std::vector<float> planar_of(const std::vector<Volume>& vols) {
  std::vector<float> out;
  for (const auto& v : vols) {
    const auto f = v.to_float();
    out.insert(out.end(), f.begin(), f.end());
  }
  return out;
}

// The single-volume scene shared with the VTK peer: T1 ramp 300..800, grey to warm white.
TransferFunction t1_tf() {
  return {{{300, {0.0f, 0.0f, 0.0f, 0.0f}},
           {550, {0.8f, 0.5f, 0.3f, 0.05f}},
           {800, {1.0f, 1.0f, 0.9f, 0.3f}}}};
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--reps" && i + 1 < argc) o.reps = std::atoi(argv[++i]);
    if (a == "--size" && i + 1 < argc) o.size = std::atoi(argv[++i]);
    if (a == "--data" && i + 1 < argc) o.data = argv[++i];
    if (a == "--only" && i + 1 < argc) o.only = argv[++i];
    if (a == "--quick") o.quick = true;
    if (a == "--main-only") o.ablations = false;
  }
  auto device = Device::open();
  std::printf("{\n  \"bench\": \"render\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
              device->info().name.c_str(), device->info().driver_version.c_str());
  std::printf("  \"cases\": [\n");
  bool first = true;
  RenderSettings base;
  base.width = base.height = o.size;
  base.camera.azimuth_deg = 30;
  base.camera.elevation_deg = 15;

  // The kidney phantom's true fractions: the first paper's three transfer functions.
  if (o.only.empty() || o.only == "phantom") {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_of(ph.fractions), kPhantomTissues);
    RenderSettings st = base;
    st.materials = phantom_materials();
    for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision}) {
      st.fusion = f;
      st.term_alpha = 0.99f;
      run_case(r, st, "phantom", ph.study.grid, o, first);
      if (f != Fusion::Composed || o.quick) continue;
      ablations(r, st, "phantom", ph.study.grid, o, first);
    }
  }

  // The phantom's kidney surfaces in the iso-surface mode, semi-transparent (Fig. 5), at
  // 512² and 1024², shaded, with and without empty-space skipping, and at one-voxel steps.
  if (o.only.empty() || o.only == "phantom-iso") {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_of(ph.fractions), kPhantomTissues);
    RenderSettings st = base;
    st.fusion = Fusion::Iso;
    st.materials = phantom_surface_materials();
    for (int size : {512, 1024}) {
      st.width = st.height = size;
      st.step_vox = 0.5f;
      st.skip_empty = true;
      run_case(r, st, "phantom-iso", ph.study.grid, o, first);
      if (o.quick) continue;
      st.skip_empty = false;
      run_case(r, st, "phantom-iso", ph.study.grid, o, first);
      // One-voxel steps: the silhouettes still match the meshes (tests/test_render_iso.cpp).
      st.skip_empty = true;
      st.step_vox = 1.0f;
      run_case(r, st, "phantom-iso", ph.study.grid, o, first);
    }
  }

  // SRI24: T1 alone (the VTK scene), then three channels with every fusion method.
  const std::string dir = o.data + "/sri24";
  if (std::filesystem::exists(dir + "/spgr.nii.gz")) {
    const Study sri =
        load_study({dir + "/spgr.nii.gz", dir + "/erly.nii.gz", dir + "/late.nii.gz"});
    {
      VolumeRenderer r(device, sri.grid, sri.channels[0].to_float(), 1);
      RenderSettings st = base;
      st.fusion = Fusion::PF_OPP;
      st.tfs = {t1_tf()};
      run_case(r, st, "sri24-t1", sri.grid, o, first);
      ablations(r, st, "sri24-t1", sri.grid, o, first);
    }
    if (!o.quick && (o.only.empty() || o.only == "sri24-3ch")) {
      VolumeRenderer r(device, sri.grid, planar_of(sri.channels), 3);
      RenderSettings st = base;
      st.tfs = {t1_tf(),
                {{{500, {0, 0, 0, 0}}, {900, {0.3f, 0.9f, 0.4f, 0.15f}}}},
                {{{400, {0, 0, 0, 0}}, {900, {0.3f, 0.5f, 1.0f, 0.15f}}}}};
      st.study_tf = t1_tf();
      for (int f = int(Fusion::PF_OPP); f <= int(Fusion::CF_MPP); ++f) {
        st.fusion = Fusion(f);
        run_case(r, st, "sri24-3ch", sri.grid, o, first);
      }
    }
  }
  std::printf("\n  ]\n}\n");
  return 0;
}
