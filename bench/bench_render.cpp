// bench/render: ms per frame and Msamples/s of the ray caster (kernels/raycast.cl) at 512²,
// with and without early termination, on the kidney phantom's tissue fractions (the first
// paper's modes) and, when ../shared/data/sri24 exists, on SRI24: one scalar volume (the
// scene bench/peers/vtk_raycast.py renders with VTK) and the three channels with every
// fusion method; and the iso-surface mode on the phantom's kidney surfaces ("phantom-iso")
// at 512² and 1024² (the first paper's Fig. 5 scene; it reports > 24 fps on a GPU); and
// gradients precomputed against on the fly ("gradients", phantom and SRI24 T1). Each
// case's ms is the median wall time of a frame (render + read-back), fps = 1000 / median;
// first_ms the warm-up frame's, which includes any gradient precomputation the case needs.
// `--only sri24-decision` times the user decisions (expression, range table; CF's rules over
// shaded colours on one ray and on packets) against max-property on SRI24's three channels
// (not part of the default run). `--only sampling`
// times trilinear samples from buffers against 3D images (Sampling::Images) on the phantom
// (composed, shaded) and SRI24 T1 (PF-OPP, shaded); not part of the default run either.
// `--only own-grids` times SRI24's three channels on their own grids against one grid, per
// method: "sri24-one-grid", then the second and third channels on a grid two voxels larger
// on every side (the same samples, through the own-grid path: its cost alone), then on a
// grid turned 20 degrees with 1.2x coarser voxels (resampled once, before timing); the
// ratios to the one-grid frame go to stderr. Not part of the default run.
// Prints one JSON object.
// Usage: bench_render [--reps N] [--size W] [--quick] [--main-only] [--data DIR] [--only CASE]
//        bench_render --front [--reps N] [--quick] [--save-dir DIR] [--method-size W]
// --front: the speed/accuracy front instead. Per fusion method, a reference image at step
// 0.05 voxel (no early termination) and, for step sizes, early-termination thresholds,
// image scales (rendered smaller, upsampled bilinearly) and empty-space skipping off, the
// RMSE and SSIM against it (bench_util.hpp) at the starting view and the ms per frame over
// `reps` turned views. SRI24 T1 (the VTK scene) at --size, the other methods at
// --method-size (256), everything at --method-size with --quick. --save-dir writes the SRI24 T1
// reference and step-2 images as PNG (for bench/peers/image_metrics.py's cross-check).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "bench_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/resample.hpp"
#include "voxfuse/study.hpp"

using namespace voxfuse;

namespace {

struct Options {
  int reps = 3, size = 512;
  bool quick = false, front = false;
  std::string save_dir;
  int method_size = 256;  ///< --front: image size of the per-method scenes
  bool ablations = true;  ///< --main-only: skip the no-termination / no-skipping reruns
  std::string data = VOXFUSE_BENCH_DATA;
  std::string only;  ///< run only the cases of this name
};

// Times `reps` frames after one warm-up (program build and first launch), prints a case and
// returns its median ms (0 when the case is not run).
double run_case(VolumeRenderer& r, RenderSettings st, const std::string& name, const Grid& g,
                const Options& o, bool& first) {
  if (!o.only.empty() && o.only != name) return 0;
  const double w0 = bench::now_s();
  r.render(st);  // warm-up: the program (usually from the disk cache) and any precomputation
  const double first_ms = (bench::now_s() - w0) * 1e3;
  std::vector<double> ms, kernel_ms;
  long long samples = 0;
  for (int i = 0; i < o.reps; ++i) {
    st.camera.azimuth_deg += 7;  // a new view each frame, as an orbiting user would
    const double t0 = bench::now_s();
    r.render(st);
    ms.push_back((bench::now_s() - t0) * 1e3);
    kernel_ms.push_back(r.last_stats().ms);
    samples += r.last_stats().samples;
  }
  const auto s = bench::stats(ms), sk = bench::stats(kernel_ms);
  const double msamples = samples / double(o.reps) * 1e-6;
  std::printf(
      "%s    {\"name\": \"%s\", \"fusion\": \"%s\", \"grid\": [%lld, %lld, %lld], "
      "\"size\": [%d, %d], \"step_vox\": %.2f, \"shading\": %s, \"early_termination\": %s, "
      "\"empty_space_skipping\": %s, \"gradient\": \"%s\", \"on_the_fly\": %s, "
      "\"sampling\": \"%s\", \"packet\": %d, "
      "\"ms\": {\"min\": %.1f, \"median\": %.1f, \"n\": %d}, \"kernel_ms\": %.1f, "
      "\"first_ms\": %.1f, "
      "\"fps\": %.1f, "
      "\"Msamples\": %.2f, \"Msamples_per_s\": %.1f}",
      first ? "" : ",\n", name.c_str(), fusion_name(st.fusion), (long long)g.dims[0],
      (long long)g.dims[1], (long long)g.dims[2], st.width, st.height, st.step_vox,
      st.shading ? "true" : "false", st.term_alpha <= 1 ? "true" : "false",
      st.skip_empty ? "true" : "false", gradient_method_name(st.gradient),
      st.gradient_on_the_fly ? "true" : "false", r.last_stats().images ? "images" : "buffers",
      r.last_stats().packet, s.min, s.median, s.n, sk.median, first_ms, 1e3 / s.median, msamples,
      msamples / (s.median * 1e-3));
  std::fflush(stdout);
  first = false;
  return s.median;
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

// The single-volume scene shared with the VTK peer: T1 ramp 300..800, grey to warm white.
TransferFunction t1_tf() {
  return {{{300, {0.0f, 0.0f, 0.0f, 0.0f}},
           {550, {0.8f, 0.5f, 0.3f, 0.05f}},
           {800, {1.0f, 1.0f, 0.9f, 0.3f}}}};
}

// g with `pad` more voxels on every side (zeros there), the same voxels inside.
Volume padded(const Volume& v, int pad) {
  Grid g = v.grid;
  for (int a = 0; a < 3; ++a) {
    g.dims[a] += 2 * pad;
    for (int r = 0; r < 3; ++r) g.affine[4 * r + 3] -= pad * g.affine[4 * r + a];
  }
  const std::vector<float> f = v.to_float();
  std::vector<float> out(size_t(g.voxels()), 0.0f);
  for (int64_t z = 0; z < v.grid.dims[2]; ++z)
    for (int64_t y = 0; y < v.grid.dims[1]; ++y)
      for (int64_t x = 0; x < v.grid.dims[0]; ++x)
        out[size_t(g.index(x + pad, y + pad, z + pad))] = f[size_t(v.grid.index(x, y, z))];
  Volume p = Volume::from_float(g, out);
  p.source = v.source;
  return p;
}

// A grid over g's box turned by deg about the world z axis through g's centre, voxels
// `scale` times g's.
Grid turned_grid(const Grid& g, double deg, double scale) {
  const auto c = g.world((g.dims[0] - 1) / 2.0, (g.dims[1] - 1) / 2.0, (g.dims[2] - 1) / 2.0);
  const double a = deg * M_PI / 180, cs = std::cos(a), sn = std::sin(a);
  const double rot[3][3] = {{cs, -sn, 0}, {sn, cs, 0}, {0, 0, 1}};
  Grid t = g;
  for (int k = 0; k < 3; ++k) {
    t.dims[k] = int64_t(std::ceil(double(g.dims[k]) / scale));
    t.spacing[k] = g.spacing[k] * scale;
  }
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) {
      double v = 0;
      for (int m = 0; m < 3; ++m) v += rot[r][m] * g.affine[4 * m + k];
      t.affine[4 * r + k] = v * scale;
    }
  for (int r = 0; r < 3; ++r) {
    double off = c[r];
    for (int k = 0; k < 3; ++k) off -= t.affine[4 * r + k] * (t.dims[k] - 1) / 2.0;
    t.affine[4 * r + 3] = off;
  }
  return t;
}

// --- The speed/accuracy front (--front) ---

// Coarse model of one ray sample, for the roofline chart: bytes of the trilinear corners
// read (8 floats per property volume, mostly served by the caches, so an upper bound on
// memory traffic) and flops (7 lerps per volume, transfer function and compositing, and
// with shading a Sobel-free gradient from 6 extra fetches and Phong).
void sample_model(int properties, bool shading, double* bytes, double* flops) {
  *bytes = 32.0 * properties;
  *flops = 21.0 * properties + 30 + (shading ? 6 * 21.0 + 40 : 0);
}

struct FrontVariant {
  std::string kind, label;
  float step = 0.5f, term = 0.99f, scale = 1;
  bool skip = true;
};

// full: every variant (the VTK scene); else steps 1 and 2, no early termination, scale 0.5
// and, when `skip_off`, empty-space skipping off (its image is the default's, only the time
// differs, and it is the slowest frame: kept for one method per scene).
std::vector<FrontVariant> front_variants(bool full, bool skip_off = true) {
  std::vector<FrontVariant> v;
  auto add = [&](std::string kind, std::string label, auto edit) {
    FrontVariant f{std::move(kind), std::move(label)};
    edit(f);
    v.push_back(f);
  };
  add("default", "step 0.5", [](FrontVariant&) {});
  for (float st : full ? std::vector<float>{0.25f, 1, 2} : std::vector<float>{1, 2})
    add("step", "step " + std::to_string(st).substr(0, 4), [&](FrontVariant& f) { f.step = st; });
  for (float t : full ? std::vector<float>{0.8f, 0.95f, 2} : std::vector<float>{2})
    add("termination",
        t > 1 ? std::string("no early term.") : "term. " + std::to_string(t).substr(0, 4),
        [&](FrontVariant& f) { f.term = t; });
  for (float sc : full ? std::vector<float>{0.5f, 0.75f} : std::vector<float>{0.5f})
    add("scale", "scale " + std::to_string(sc).substr(0, 4),
        [&](FrontVariant& f) { f.scale = sc; });
  if (full || skip_off) add("skip", "no skipping", [](FrontVariant& f) { f.skip = false; });
  return v;
}

void front_scene(VolumeRenderer& r, RenderSettings base, const std::string& scene,
                 const std::vector<FrontVariant>& variants, int properties, const Options& o,
                 bool& first, const std::string& save_as) {
  const int W = base.width, H = base.height;
  RenderSettings ref = base;
  ref.step_vox = 0.05f;
  ref.term_alpha = 2;
  ref.skip_empty = true;  // skipping leaves images unchanged (tests/test_render.cpp)
  r.render(ref);          // warm-up
  const double tr0 = bench::now_s();
  const Image reference = r.render(ref);
  const double ref_ms = (bench::now_s() - tr0) * 1e3;
  if (!save_as.empty()) write_image(o.save_dir + "/" + save_as + "-reference.png", reference);
  double mb = 0, mf = 0;
  sample_model(properties, base.shading, &mb, &mf);
  for (const FrontVariant& v : variants) {
    RenderSettings st = base;
    st.step_vox = v.step;
    st.term_alpha = v.term;
    st.skip_empty = v.skip;
    st.width = std::max(8, int(std::lround(W * v.scale)));
    st.height = std::max(8, int(std::lround(H * v.scale)));
    auto frame = [&](const RenderSettings& s) {
      Image im = r.render(s);
      return s.width == W ? im : bench::upsample(im, W, H);
    };
    const Image img = frame(st);  // also the warm-up
    const double rmse = bench::image_rmse(img, reference), ssim = bench::image_ssim(img, reference);
    if (!save_as.empty() && v.kind == "step" && v.step == 2.0f)
      write_image(o.save_dir + "/" + save_as + "-step2.png", img);
    std::vector<double> ms;
    long long samples = 0;
    for (int i = 0; i < o.reps; ++i) {
      st.camera.azimuth_deg += 7;
      const double t0 = bench::now_s();
      frame(st);
      ms.push_back((bench::now_s() - t0) * 1e3);
      samples += r.last_stats().samples;
    }
    const auto s = bench::stats(ms);
    const double sps = samples / double(o.reps) / (s.median * 1e-3);
    std::printf(
        "%s    {\"scene\": \"%s\", \"fusion\": \"%s\", \"kind\": \"%s\", \"label\": \"%s\", "
        "\"size\": [%d, %d], \"render_size\": [%d, %d], \"step_vox\": %.3g, "
        "\"early_termination\": %s, \"term_alpha\": %.3g, \"empty_space_skipping\": %s, "
        "\"ms\": {\"min\": %.1f, \"median\": %.1f, \"n\": %d}, \"rmse\": %.6f, \"ssim\": %.6f, "
        "\"Msamples_per_frame\": %.2f, \"Msamples_per_s\": %.1f, \"reference_ms\": %.0f, "
        "\"model_bytes_per_sample\": %.0f, \"model_flops_per_sample\": %.0f, "
        "\"GB_per_s\": %.3f, \"GFLOP_per_s\": %.3f}",
        first ? "" : ",\n", scene.c_str(), fusion_name(base.fusion), v.kind.c_str(),
        v.label.c_str(), W, H, st.width, st.height, v.step, v.term <= 1 ? "true" : "false", v.term,
        v.skip ? "true" : "false", s.min, s.median, s.n, rmse, ssim,
        samples / double(o.reps) * 1e-6, sps * 1e-6, ref_ms, mb, mf, sps * mb * 1e-9,
        sps * mf * 1e-9);
    std::fflush(stdout);
    first = false;
  }
}

int run_front(std::shared_ptr<Device> device, const Options& o, RenderSettings base) {
  // The per-method scenes (and, with --quick, every scene) at --method-size, so that their
  // step-0.05 references stay affordable on a CPU.
  RenderSettings small = base;
  small.width = small.height = o.method_size;
  if (o.quick) base = small;
  bool first = true;
  std::printf("  \"reference\": {\"step_vox\": 0.05, \"early_termination\": false},\n");
  std::printf("  \"reps\": %d,\n", o.reps);
  std::printf("  \"front\": [\n");
  const std::string dir = o.data + "/sri24";
  const bool have_sri = std::filesystem::exists(dir + "/spgr.nii.gz");
  if (have_sri) {
    const Study sri =
        load_study({dir + "/spgr.nii.gz", dir + "/erly.nii.gz", dir + "/late.nii.gz"});
    {
      VolumeRenderer r(device, sri.grid, sri.channels[0].to_float(), 1);
      RenderSettings st = base;
      st.fusion = Fusion::PF_OPP;
      st.tfs = {t1_tf()};
      front_scene(r, st, "sri24-t1", front_variants(!o.quick), 1, o, first,
                  o.save_dir.empty() ? "" : "sri24-t1");
    }
    if (!o.quick) {
      VolumeRenderer r(device, sri.grid, planar_floats(sri.channels), 3);
      RenderSettings st = base;
      st.tfs = {t1_tf(),
                {{{500, {0, 0, 0, 0}}, {900, {0.3f, 0.9f, 0.4f, 0.15f}}}},
                {{{400, {0, 0, 0, 0}}, {900, {0.3f, 0.5f, 1.0f, 0.15f}}}}};
      st.study_tf = t1_tf();
      for (int f = int(Fusion::PF_OPP); f <= int(Fusion::CF_MPP); ++f) {
        st.fusion = Fusion(f);
        st.width = st.height = small.width;
        front_scene(r, st, "sri24-3ch", front_variants(false, st.fusion == Fusion::PF_OPP), 3, o,
                    first, "");
      }
    }
  }
  {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_floats(ph.fractions), kPhantomTissues);
    RenderSettings st = small;
    st.materials = phantom_materials();
    for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision}) {
      if (o.quick && f != Fusion::Composed) continue;
      st.fusion = f;
      front_scene(r, st, "phantom", front_variants(false, f == Fusion::Composed), kPhantomTissues,
                  o, first, "");
    }
  }
  std::printf("\n  ]\n}\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  bool main_only = false;
  CLI::App app{
      "Ray-casting speed (ms per frame, Msamples/s) on the kidney phantom and SRI24, "
      "or with --front the speed/accuracy front; prints JSON.",
      "bench_render"};
  bench::add_count(app, "--reps", o.reps, "Timed frames per case (front: per variant)");
  bench::add_count(app, "--size", o.size, "Image width and height (front: the SRI24 T1 scene)",
                   16384);
  app.add_flag("--quick", o.quick, "Fewer cases");
  app.add_flag("--main-only", main_only,
               "Skip the reruns without early termination and without empty-space skipping");
  app.add_option("--data", o.data, "Folder holding sri24/ (SRI24 cases are skipped without it)")
      ->check(CLI::ExistingDirectory)
      ->capture_default_str();
  app.add_option("--only", o.only,
                 "Run only this case: phantom, gradients, phantom-iso, sri24-t1, sri24-3ch, or "
                 "the opt-in sampling, packets, sri24-decision, own-grids")
      ->check(CLI::IsMember({"phantom", "gradients", "phantom-iso", "sri24-t1", "sri24-3ch",
                             "sampling", "packets", "sri24-decision", "own-grids"}));
  app.add_flag("--front", o.front, "The speed/accuracy front instead of the speed cases");
  app.add_option("--save-dir", o.save_dir,
                 "Front: write the SRI24 T1 reference and step-2 images as PNG here")
      ->check(CLI::ExistingDirectory);
  bench::add_count(app, "--method-size", o.method_size,
                   "Front: image size of the per-method scenes (and of every scene with --quick)",
                   16384);
  if (auto status = bench::parse_command_line(app, argc, argv)) return *status;
  o.ablations = !main_only;
  auto device = Device::open();
  std::printf("{\n  \"bench\": \"render\",\n  \"device\": \"%s\",\n  \"driver\": \"%s\",\n",
              device->info().name.c_str(), device->info().driver_version.c_str());
  RenderSettings base;
  base.width = base.height = o.size;
  base.camera.azimuth_deg = 30;
  base.camera.elevation_deg = 15;
  // Framed as VTK's peer frames it (its camera fits the volume's bounds) and as the recorded
  // figures were: the whole grid, not the occupied region.
  base.camera.fit = CameraFit::Grid;
  if (o.front) return run_front(device, o, base);
  std::printf("  \"cases\": [\n");
  bool first = true;

  // The kidney phantom's true fractions: the first paper's three transfer functions.
  if (o.only.empty() || o.only == "phantom") {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_floats(ph.fractions), kPhantomTissues);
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

  // Gradients precomputed (float4 volumes, interpolated) against on the fly (differences of
  // trilinear samples in the ray loop), Sobel and central, on the phantom (the density's
  // gradient, shaded composed) and SRI24's T1 (the channel's, PF-OPP).
  if (o.only.empty() || o.only == "gradients") {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_floats(ph.fractions), kPhantomTissues);
    RenderSettings st = base;
    st.materials = phantom_materials();
    for (GradientMethod m : {GradientMethod::Sobel, GradientMethod::Central})
      for (bool otf : {false, true}) {
        st.gradient = m;
        st.gradient_on_the_fly = otf;
        run_case(r, st, "gradients", ph.study.grid, o, first);
      }
    const std::string sdir = o.data + "/sri24";
    if (!o.quick && std::filesystem::exists(sdir + "/spgr.nii.gz")) {
      const Study sri = load_study({sdir + "/spgr.nii.gz"});
      VolumeRenderer rs(device, sri.grid, sri.channels[0].to_float(), 1);
      RenderSettings ss = base;
      ss.fusion = Fusion::PF_OPP;
      ss.tfs = {t1_tf()};
      for (GradientMethod m : {GradientMethod::Sobel, GradientMethod::Central})
        for (bool otf : {false, true}) {
          ss.gradient = m;
          ss.gradient_on_the_fly = otf;
          run_case(rs, ss, "gradients", sri.grid, o, first);
        }
    }
  }

  // Buffers against 3D images (opt-in: --only sampling).
  if (o.only == "sampling") {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_floats(ph.fractions), kPhantomTissues);
    RenderSettings st = base;
    st.materials = phantom_materials();
    for (Sampling sm : {Sampling::Buffers, Sampling::Images}) {
      st.sampling = sm;
      run_case(r, st, "sampling", ph.study.grid, o, first);
    }
    const std::string sdir = o.data + "/sri24";
    if (std::filesystem::exists(sdir + "/spgr.nii.gz")) {
      const Study sri = load_study({sdir + "/spgr.nii.gz"});
      VolumeRenderer rs(device, sri.grid, sri.channels[0].to_float(), 1);
      RenderSettings ss = base;
      ss.fusion = Fusion::PF_OPP;
      ss.tfs = {t1_tf()};
      for (Sampling sm : {Sampling::Buffers, Sampling::Images}) {
        ss.sampling = sm;
        run_case(rs, ss, "sampling", sri.grid, o, first);
      }
    }
  }

  // The phantom's kidney surfaces in the iso-surface mode, semi-transparent (Fig. 5), at
  // 512² and 1024², shaded, with and without empty-space skipping, and at one-voxel steps.
  if (o.only.empty() || o.only == "phantom-iso") {
    const Phantom ph = make_phantom(PhantomParams{});
    VolumeRenderer r(device, ph.study.grid, planar_floats(ph.fractions), kPhantomTissues);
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
      // One ray per work item against packets of 8 and 16 (opt-in: --only packets), shaded
      // and unshaded, with each packet image's largest channel difference from the one-ray
      // image of the same view.
      if (o.only == "packets") {
        for (bool shade : {true, false}) {
          st.shading = shade;
          for (int pk : {0, 8, 16}) {
            st.packet = pk;
            run_case(r, st, "packets", sri.grid, o, first);
          }
          RenderSettings a = st, b = st;
          a.packet = 0;
          b.packet = 16;
          const Image ia = r.render(a), ib = r.render(b);
          float d = 0;
          for (size_t i = 0; i < ia.rgba.size(); ++i)
            d = std::max(d, std::abs(ia.rgba[i] - ib.rgba[i]));
          std::fprintf(stderr, "packets: shading %d: largest channel difference %.3g (%.2f/255)\n",
                       int(shade), d, d * 255);
        }
      }
    }
    if (!o.quick && (o.only.empty() || o.only == "sri24-3ch")) {
      VolumeRenderer r(device, sri.grid, planar_floats(sri.channels), 3);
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
  // SRI24's three channels on their own grids against one grid, per method (--only own-grids).
  if (std::filesystem::exists(dir + "/spgr.nii.gz") && o.only == "own-grids") {
    const Study sri =
        load_study({dir + "/spgr.nii.gz", dir + "/erly.nii.gz", dir + "/late.nii.gz"});
    const Grid turned = turned_grid(sri.grid, 20, 1.2);
    const std::vector<Volume> layouts[] = {
        sri.channels,
        {sri.channels[0], padded(sri.channels[1], 2), padded(sri.channels[2], 2)},
        {sri.channels[0], resample(*device, sri.channels[1], turned).values,
         resample(*device, sri.channels[2], turned).values}};
    const char* names[] = {"sri24-one-grid", "sri24-own-grids-padded", "sri24-own-grids-turned"};
    RenderSettings st = base;
    st.tfs = {t1_tf(),
              {{{500, {0, 0, 0, 0}}, {900, {0.3f, 0.9f, 0.4f, 0.15f}}}},
              {{{400, {0, 0, 0, 0}}, {900, {0.3f, 0.5f, 1.0f, 0.15f}}}}};
    st.study_tf = t1_tf();
    Options all = o;
    all.only.clear();
    std::vector<std::unique_ptr<VolumeRenderer>> renderers;
    for (int l = 0; l < 3; ++l) {
      const double t0 = bench::now_s();
      renderers.push_back(std::make_unique<VolumeRenderer>(device, sri.grid, layouts[l]));
      std::fprintf(stderr, "own-grids: %-24s renderer built in %.0f ms (upload, brick ranges)\n",
                   names[l], (bench::now_s() - t0) * 1e3);
    }
    // Per method the one-grid frame before and after the two own-grid ones (the ratios to
    // their mean), packets and, for two methods, the one-ray kernel (what a GPU runs, and the
    // pipelines packets do not serve).
    for (int f = int(Fusion::PF_OPP); f <= int(Fusion::CF_MPP); ++f)
      for (int packet : {-1, 0}) {
        st.fusion = Fusion(f);
        st.packet = packet;
        if (packet == 0 && st.fusion != Fusion::PF_OPP && st.fusion != Fusion::SF_MPP) continue;
        double ms[3];
        for (int l = 0; l < 3; ++l)
          ms[l] = run_case(*renderers[l], st, names[l], sri.grid, all, first);
        const double one =
            0.5 * (ms[0] + run_case(*renderers[0], st, names[0], sri.grid, all, first));
        for (int l = 1; l < 3; ++l)
          std::fprintf(stderr,
                       "own-grids: %-24s %-8s %s %.1f ms, %.2fx the one-grid frame (%.1f)\n",
                       names[l], fusion_name(st.fusion), packet ? "packets" : "one ray", ms[l],
                       ms[l] / one, one);
      }
  }
  // SRI24's three channels under the user decisions: max-property, an expression that
  // computes the same choice, another expression and a range table, per method, so the
  // cost of a compiled-in expression and of the table's rule search shows against max.
  if (std::filesystem::exists(dir + "/spgr.nii.gz") && o.only == "sri24-decision") {
    const Study sri =
        load_study({dir + "/spgr.nii.gz", dir + "/erly.nii.gz", dir + "/late.nii.gz"});
    VolumeRenderer r(device, sri.grid, planar_floats(sri.channels), 3);
    RenderSettings st = base;
    st.tfs = {t1_tf(),
              {{{500, {0, 0, 0, 0}}, {900, {0.3f, 0.9f, 0.4f, 0.15f}}}},
              {{{400, {0, 0, 0, 0}}, {900, {0.3f, 0.5f, 1.0f, 0.15f}}}}};
    Options all = o;
    all.only.clear();
    const struct {
      Fusion fusion;
      const char *same_as_max, *other, *ranges;
    } cases[] = {{Fusion::PF_OPP, "p1 >= p2 && p1 >= p3 ? 1 : (p2 >= p3 ? 2 : 3)",
                  "p3 > 600 && p1 < 400 ? 3 : (p2 > 700 ? 2 : 1)",
                  R"({"ranges": [{"when": {"p3": [600, null], "p1": [null, 400]}, "select": 3},
                        {"when": {"p2": [700, null]}, "select": 2}], "default": 1})"},
                 {Fusion::PGF_OPP, "g1 >= g2 && g1 >= g3 ? 1 : (g2 >= g3 ? 2 : 3)",
                  "g1 > 40 && p1 > 500 ? 1 : (g3 > g2 ? 3 : 2)",
                  R"({"ranges": [{"when": {"g1": [40, null], "p1": [500, null]}, "select": 1},
                        {"when": {"g3": [null, 20]}, "select": 2}], "default": 3})"},
                 {Fusion::MF_OPP, "a1 >= a2 && a1 >= a3 ? 1 : (a2 >= a3 ? 2 : 3)",
                  "a3 > 0.1 ? 3 : (a1 >= a2 ? 1 : 2)",
                  R"({"ranges": [{"when": {"a3": [0.1, null]}, "select": 3},
                        {"when": {"a2": [0.05, null]}, "select": 2}], "default": 1})"},
                 {Fusion::MF_MPP, "a1 >= a2 && a1 >= a3, a2 > a1 && a2 >= a3, a3 > a1 && a3 > a2",
                  "a1, 0.5 * a2, p3 > 600 ? a3 : 0",
                  R"({"ranges": [{"when": {"a3": [0.1, null]}, "weights": [1, 0, 2]}],
             "default": [1, 1, 1]})"}};
    for (const auto& c : cases) {
      st.fusion = c.fusion;
      const unsigned reads = decision_inputs(c.fusion);
      st.decision = Decision::MaxProperty;
      run_case(r, st, "sri24-decision-max", sri.grid, all, first);
      st.decision = Decision::Expression;
      st.expression = parse_decision_expression(c.same_as_max, 3, is_mpp(c.fusion), reads);
      run_case(r, st, "sri24-decision-expr-max", sri.grid, all, first);
      st.expression = parse_decision_expression(c.other, 3, is_mpp(c.fusion), reads);
      run_case(r, st, "sri24-decision-expr", sri.grid, all, first);
      st.decision = Decision::Ranges;
      st.ranges = parse_range_table(c.ranges, 3, is_mpp(c.fusion), reads, "bench");
      run_case(r, st, "sri24-decision-ranges", sri.grid, all, first);
    }
    // Rules over CF's shaded colours: one ray per work item, then packets.
    for (Fusion f : {Fusion::CF_OPP, Fusion::CF_MPP}) {
      st.fusion = f;
      st.decision = Decision::Expression;
      st.expression = parse_decision_expression(
          f == Fusion::CF_OPP ? "red1 > 0.5 ? 1 : (blue3 > green2 ? 3 : 2)" : "red1, green2, blue3",
          3, is_mpp(f), decision_inputs(f));
      for (int packet : {0, -1}) {
        st.packet = packet;
        run_case(r, st, "sri24-decision-colours", sri.grid, all, first);
      }
      st.packet = -1;
    }
  }
  std::printf("\n  ]\n}\n");
  return 0;
}
