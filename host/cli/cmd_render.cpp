// `voxfuse render`: ray-casts aligned channels (fusion methods, with per-channel transfer
// functions) or tissue probabilities (--probs, the first paper's modes) into a PNG or EXR.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "cli/commands.hpp"
#include "cli/grid_options.hpp"
#include "cli/option_checks.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/material.hpp"
#include "voxfuse/progress.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::cli {
namespace {

namespace fs = std::filesystem;

struct RenderOptions {
  std::vector<std::string> channels, tf_files, materials, surfaces;
  std::string probs, mode, decision = "max", out = "render.png";  // mode "": by the inputs
  std::vector<int> size = {512, 512};
  std::vector<float> weights;
  int index = 0;
  // The first view (world is RAS+, so superior is up; the orbit's 0 looks along +y from
  // behind).
  double azimuth = kFirstViewAzimuth, elevation = kFirstViewElevation, fov = 30, zoom = 1;
  float step = 0.5f, iso = 0.5f;
  bool ortho = false, no_shading = false, no_early = false;
  std::string shading = "phong", gradient = "sobel", sampling = "auto", fit = "occupied";
  bool gradient_otf = false, gradient_norm = false, grey = false;
  // Volumes on their own grids: resampled onto one reference grid before rendering.
  std::string grid, interpolation = "trilinear";
  std::vector<std::string> transforms;  // --transform VOLUME=FILE
  bool same_frame = false;
  float depth_cue = 0;
  std::vector<float> attenuation, point_light;
  int turntable = 0;         // frames around the azimuth; 0: one image
  std::vector<int> preview;  // --preview [F]: F (default 2) given, or empty
  int preview_factor = 0;    // 0: no preview
  bool out_given = false;
  std::vector<std::string> channel_only_given;  // channel-mode options the user set
};

double wall_ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// `out` with `tag` before its extension(s): "a/b.png" + "_preview" -> "a/b_preview.png".
std::string tagged(const std::string& out, const std::string& tag) {
  const fs::path p(out);
  std::string name = p.filename().string();
  const auto dot = name.find('.');
  name = dot == std::string::npos ? name + tag : name.substr(0, dot) + tag + name.substr(dot);
  return (p.parent_path() / name).string();
}

// One image, a preview plus the full frame, or a turntable of frame_NNN.png in a folder.
void emit(SceneRenderer& renderer, const RenderOptions& o, const std::string& out,
          const std::string& what) {
  RenderStats st;
  // One frame of the chosen options (turntable position, preview downscale).
  const auto frame = [&](const SceneRenderOptions& ro, RenderStats& stats) {
    Image img = renderer.render(ro);
    stats = renderer.last_stats();
    return img;
  };
  if (o.turntable > 0) {
    fs::create_directories(out);
    double ms = 0;
    for (int k = 0; k < o.turntable; ++k) {
      SceneRenderOptions ro;
      ro.frame = k;
      ro.frames = o.turntable;
      char name[32];
      std::snprintf(name, sizeof name, "frame_%03d.png", k);
      write_image((fs::path(out) / name).string(), frame(ro, st));
      ms += st.ms;
    }
    std::printf(
        "voxfuse render: wrote %d turntable frames %s/frame_000.png ... (%s, %.0f ms/frame)\n",
        o.turntable, out.c_str(), what.c_str(), ms / o.turntable);
    return;
  }
  if (o.preview_factor > 0) {
    SceneRenderOptions ro;
    ro.downscale = o.preview_factor;
    const auto t0 = std::chrono::steady_clock::now();
    const Image pv = frame(ro, st);
    const double wall = wall_ms_since(t0);
    const std::string pv_out = tagged(out, "_preview");
    write_image(pv_out, pv);
    std::printf(
        "voxfuse render: preview %s (%dx%d, 1/%d resolution, step x2): %.0f ms on the "
        "device, %.0f ms in all\n",
        pv_out.c_str(), pv.width, pv.height, o.preview_factor, st.ms, wall);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const Image img = frame(SceneRenderOptions{}, st);
  const double wall = wall_ms_since(t0);
  write_image(out, img);
  std::printf("voxfuse render: wrote %s (%dx%d, %s, %.0f ms%s, %.1f Msamples%s)\n", out.c_str(),
              img.width, img.height, what.c_str(), st.ms,
              o.preview_factor > 0
                  ? (", full frame; " + std::to_string(int(wall + 0.5)) + " ms in all").c_str()
                  : "",
              st.samples * 1e-6,
              st.images   ? ", 3D images"
              : st.packet ? ", ray packets"
                          : "");
}

// `voxfuse render scene.json`: every cluster of the scene file into one image.
void run_scene(const RenderOptions& o, const Globals& g) {
  if (!o.channel_only_given.empty())
    throw Error("render: " + o.channel_only_given[0] +
                " does not apply to a scene file (set it in the scene instead)");
  const Scene scene = read_scene(o.channels[0]);  // parsed and checked before the device
  const std::string out = o.turntable > 0
                              ? (o.out_given ? o.out : std::string("turntable"))
                              : (o.out_given || scene.output.empty() ? o.out : scene.output);
  Progress progress("render", 3, g.quiet);
  progress.step("opening the OpenCL device");
  auto device = Device::open(g.device);
  progress.step("reading volumes");
  SceneRenderer renderer(device, scene);
  progress.step("rendering on " + device->info().name);
  const std::string what =
      std::to_string(scene.clusters.size()) + " cluster" + (scene.clusters.size() == 1 ? "" : "s");
  emit(renderer, o, out, what);
  progress.done();
}

// Materials: --material NAME=r,g,b,a wins, then the named tissues' (surface opacities for
// the iso-surface mode, so its surfaces are not as faint as volume opacities), then a palette.
std::vector<Material> pick_materials(const std::vector<std::string>& files,
                                     const std::vector<std::string>& given, bool surfaces,
                                     std::vector<bool>* graded) {
  std::map<std::string, Material> named;
  for (const auto& g : given) {
    Material m;
    char name[128];
    if (std::sscanf(g.c_str(), "%127[^=]=%f,%f,%f,%f", name, &m.colour[0], &m.colour[1],
                    &m.colour[2], &m.opacity) != 5)
      throw Error("--material \"" + g + "\": expected NAME=r,g,b,alpha");
    for (int c = 0; c < 3; ++c)
      limits::require("--material " + std::string(name) + " colour", m.colour[c], limits::kUnit);
    limits::require("--material " + std::string(name) + " alpha", m.opacity, limits::kUnit);
    named[name] = m;
  }
  std::vector<std::string> known;
  for (const auto& f : files) known.push_back(tissue_of(f));
  for (const auto& [name, m] : named)
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      std::string list;
      for (const auto& n : known) list += (list.empty() ? "" : ", ") + n;
      throw Error("--material " + name + ": no probability volume of that name (" + list + ")");
    }
  std::vector<Material> out;
  graded->clear();
  for (size_t k = 0; k < files.size(); ++k) {
    const std::string t = tissue_of(files[k]);
    Material m = default_material(t, int(k));
    if (const Material* s = surfaces ? tissue_material(t, true) : nullptr) m = *s;
    out.push_back(named.count(t) ? named[t] : m);
    // The palette's materials (no name of the tissue table, none given) in the volume modes
    // get their opacity from their depth once the volumes are read.
    graded->push_back(!surfaces && !named.count(t) && !tissue_material(t) && t != "background");
  }
  return out;
}

// A channel's name for --surface: its file name without folder and extension.
std::string channel_name(const std::string& path) {
  std::string n = fs::path(path).filename().string();
  const auto nii = n.find(".nii");
  return n.substr(0, nii != std::string::npos ? nii : n.rfind('.'));
}

// --surface NAME=ka,kd,ks,shininess gives the volumes named NAME (among `names`) their own
// surface coefficients; the others keep the cluster's. A NAME that is none of `names` is an
// error listing them. None given: {}.
std::vector<Surface> pick_surfaces(const std::vector<std::string>& names,
                                   const std::vector<std::string>& given, const SceneShading& sh) {
  if (given.empty()) return {};
  std::vector<Surface> out(names.size(), Surface{sh.ka, sh.kd, sh.ks, sh.shininess});
  for (const auto& g : given) {
    Surface k;
    char name[128];
    if (std::sscanf(g.c_str(), "%127[^=]=%f,%f,%f,%f", name, &k.ka, &k.kd, &k.ks, &k.shininess) !=
        5)
      throw Error("--surface \"" + g + "\": expected NAME=ka,kd,ks,shininess");
    const std::string what = "--surface " + std::string(name);
    limits::require(what + " ka", k.ka, limits::kCoefficient);
    limits::require(what + " kd", k.kd, limits::kCoefficient);
    limits::require(what + " ks", k.ks, limits::kCoefficient);
    limits::require(what + " shininess", k.shininess, limits::kShininess);
    if (std::find(names.begin(), names.end(), name) == names.end()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      throw Error("--surface " + std::string(name) + ": no volume of that name (" + list + ")");
    }
    for (size_t i = 0; i < names.size(); ++i)
      if (names[i] == name) out[i] = k;
  }
  return out;
}

// --decision: max, proportional, fixed, expr:EXPRESSION or ranges:TABLE, checked against the
// mode and the n channels before any volume is read. TABLE is inline JSON when it starts (after
// blanks) with '{' or '[', else a file name, so "./{a}.json" names a file.
void set_decision(const std::string& spec, SceneCluster& c, int n) {
  const auto prefixed = [&](const char* p) { return spec.rfind(p, 0) == 0; };
  if (!prefixed("expr:") && !prefixed("ranges:")) {
    c.decision = parse_decision(spec);
    if (c.decision == Decision::Expression || c.decision == Decision::Ranges)
      throw Error("render: --decision " + spec +
                  " needs its text: expr:EXPRESSION or ranges:TABLE");
    return;
  }
  const unsigned reads = decision_inputs(c.fusion);
  if (reads == 0)
    throw Error(std::string("render: mode ") + fusion_name(c.fusion) +
                " takes no decision function");
  if (prefixed("expr:")) {
    try {
      c.expression = parse_decision_expression(spec.substr(5), n, is_mpp(c.fusion), reads);
    } catch (const DecisionError& e) {
      throw Error("render: --decision expr: " + e.detail());
    }
    c.decision = Decision::Expression;
    return;
  }
  std::string text = spec.substr(7), where = "--decision ranges:";
  const size_t first = text.find_first_not_of(" \t\n\r");
  if (first == std::string::npos || (text[first] != '{' && text[first] != '[')) {  // a file
    std::error_code ec;
    if (fs::is_directory(text, ec))
      throw Error("render: --decision ranges: \"" + text + "\" is a folder, not a table file");
    std::ifstream in(text);
    if (!in)
      throw Error("render: --decision ranges: cannot open \"" + text +
                  "\": " + std::strerror(errno));
    where = text + ":";
    std::ostringstream all;
    all << in.rdbuf();
    text = all.str();
  }
  c.ranges = parse_range_table(text, n, is_mpp(c.fusion), reads, "render: " + where);
  c.decision = Decision::Ranges;
}

// The command line's camera, lights, preferences and shading.
SceneView view_of(const RenderOptions& o) {
  SceneView v;
  v.camera.azimuth_deg = o.azimuth;
  v.camera.elevation_deg = o.elevation;
  v.camera.fov_deg = o.fov;
  v.camera.zoom = o.zoom;
  v.camera.orthographic = o.ortho;
  v.camera.fit = o.fit == "grid" ? CameraFit::Grid : CameraFit::Occupied;
  ScenePreferences& p = v.prefs;
  p.step_vox = o.step;
  SceneShading& sh = v.shading;
  sh.model = parse_shading_model(o.shading);
  p.gradient = parse_gradient_method(o.gradient);
  p.gradient_on_the_fly = o.gradient_otf;
  p.sampling = parse_sampling(o.sampling);
  p.gradient_of_norm = o.gradient_norm;
  if (o.no_shading) sh.model = ShadingModel::EmissionAbsorption;  // whatever --shading says
  sh.phong = sh.model == ShadingModel::Phong || sh.model == ShadingModel::Hybrid;
  sh.grey_value = o.grey;
  sh.depth_cue = o.depth_cue;
  if (!o.attenuation.empty())
    sh.attenuation = {o.attenuation[0], o.attenuation[1], o.attenuation[2]};
  if (!o.point_light.empty()) {
    v.lights[0].point = true;
    v.lights[0].position = {o.point_light[0], o.point_light[1], o.point_light[2]};
  }
  if (o.no_early) p.term_alpha = 2;
  return v;
}

// The one-cluster scene of the options, checked before the device opens; its volumes are
// added once it is open (add_volumes). No path: its errors name no scene.
Scene scene_of(const RenderOptions& o) {
  Scene scene;
  SceneCluster& c = scene.clusters.emplace_back();
  // Without --mode: the first paper's composed mode over probabilities, else one channel's
  // (or several channels') PF-OPP, so `voxfuse render t1.nii.gz` renders the volume.
  c.fusion = parse_fusion(!o.mode.empty() ? o.mode : o.probs.empty() ? "PF-OPP" : "composed");
  const bool materials = is_material_mode(c.fusion);
  set_decision(o.decision, c, materials ? 0 : int(o.channels.size()));
  if (o.gradient_norm && fusion_info(c.fusion).key == VF_FK_GRAD &&
      (c.decision == Decision::MaxProperty || c.decision == Decision::Proportional))
    throw Error(std::string("render: --mode ") + fusion_name(c.fusion) + " with --decision " +
                decision_name(c.decision) +
                " compares per-channel gradient magnitudes; --gradient-norm gives every "
                "channel the same one");
  scene.width = o.size[0];
  scene.height = o.size[1];
  c.view = view_of(o);
  scene.view = c.view;
  c.iso = o.iso;
  c.weights = o.weights;
  c.fixed_index = o.index;
  if (materials && o.probs.empty())
    throw Error(std::string("render: mode ") + fusion_name(c.fusion) + " needs --probs DIR");
  if (!materials && o.channels.empty())
    throw Error(std::string("render: mode ") + fusion_name(c.fusion) + " needs channel volumes");
  // Channels and probabilities are read as one study, so they must share one grid or lie in
  // one world frame (as classify takes them).
  c.one_study = true;
  c.grid = o.grid;
  c.interpolation = o.interpolation;
  c.same_frame = o.same_frame;
  return scene;
}

// The cluster's volumes: the channel files as objects (with --tf's transfer functions and
// --surface's coefficients in the channel modes), the probabilities of --probs with their
// materials (and --surface's) in the material modes, and --transform's affines.
void add_volumes(const RenderOptions& o, SceneCluster& c) {
  const bool materials = is_material_mode(c.fusion);
  if (!o.probs.empty()) {
    c.probabilities = o.probs;
    c.prob_files = probability_files(o.probs);
  }
  std::vector<std::string> names;  // --surface's volume names
  std::vector<Surface> surfaces;   // the channels' (none: the shading's)
  if (materials) {
    for (const auto& f : c.prob_files) names.push_back(tissue_of(f));
    c.materials =
        pick_materials(c.prob_files, o.materials, c.fusion == Fusion::Iso, &c.depth_graded);
    c.surfaces = pick_surfaces(names, o.surfaces, c.view.shading);
  } else {
    for (const auto& f : o.channels) names.push_back(channel_name(f));
    surfaces = pick_surfaces(names, o.surfaces, c.view.shading);
  }
  for (const std::string& t : o.transforms) c.transforms.push_back(parse_volume_transform(t));
  if (!materials && !o.tf_files.empty() && o.tf_files.size() != o.channels.size())
    throw Error("render: " + std::to_string(o.tf_files.size()) + " --tf files for " +
                std::to_string(o.channels.size()) + " channels");
  const SceneShading& sh = c.view.shading;
  for (size_t k = 0; k < o.channels.size(); ++k) {
    SceneObject ob;
    ob.name = channel_name(o.channels[k]);
    ob.file = o.channels[k];
    if (!materials && !o.tf_files.empty()) ob.tf = read_transfer_function(o.tf_files[k]);
    ob.surface = surfaces.empty() ? Surface{sh.ka, sh.kd, sh.ks, sh.shininess} : surfaces[k];
    ob.view = c.view;
    c.objects.push_back(std::move(ob));
  }
}

// How the volumes met the reference grid, on stderr.
void report_grid(const RayGrid& grid) {
  const auto& d = grid.reference.dims;
  if (grid.resampled)
    std::fprintf(stderr, "voxfuse render: resampled onto a %lldx%lldx%lld reference grid\n",
                 (long long)d[0], (long long)d[1], (long long)d[2]);
  else if (grid.per_volume)
    std::fprintf(stderr,
                 "voxfuse render: each channel sampled on its own grid, rays on a "
                 "%lldx%lldx%lld reference grid\n",
                 (long long)d[0], (long long)d[1], (long long)d[2]);
}

void run(const RenderOptions& o, const Globals& g) {
  if (o.turntable < 0) throw Error("render: --turntable takes a positive frame count");
  if (o.preview_factor != 0 && o.preview_factor != 2 && o.preview_factor != 4)
    throw Error("render: --preview takes 2 (half resolution) or 4 (quarter)");
  if (o.turntable > 0 && o.preview_factor > 0)
    throw Error("render: --preview and --turntable do not combine");
  if (o.turntable > 0 && o.out_given && fs::path(o.out).has_extension())
    throw Error("render: with --turntable, -o names a folder for frame_000.png ... (got \"" +
                o.out + "\")");
  const auto is_scene = [](const std::string& f) {
    return f.size() > 5 && f.compare(f.size() - 5, 5, ".json") == 0;
  };
  if (std::any_of(o.channels.begin(), o.channels.end(), is_scene)) {
    if (o.channels.size() != 1) throw Error("render: a scene file (.json) is rendered alone");
    return run_scene(o, g);
  }
  if (o.channels.empty() && o.probs.empty())
    throw Error("render: give channel volumes, --probs DIR, or both");
  if (o.size.size() != 2 || o.size[0] < 1 || o.size[1] < 1)
    throw Error("render: --size takes two positive numbers");
  Scene scene = scene_of(o);
  Progress progress("render", 3, g.quiet);
  progress.step("opening the OpenCL device");
  auto device = Device::open(g.device);
  progress.step("reading volumes");
  add_volumes(o, scene.clusters[0]);
  SceneRenderer renderer(device, scene);
  if (!g.quiet) report_grid(renderer.grid(0));
  progress.step("rendering on " + device->info().name);
  const std::string out = o.turntable > 0 && !o.out_given ? std::string("turntable") : o.out;
  emit(renderer, o, out, fusion_name(scene.clusters[0].fusion));
  progress.done();
}

}  // namespace

void add_render(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "render", "Ray-cast aligned channels or tissue probabilities into a PNG or EXR image");
  auto o = std::make_shared<RenderOptions>();
  cmd->add_option("channels", o->channels,
                  "Channel volumes (NIfTI, raw, or a DICOM series as DIR or PATH#ID, see `voxfuse "
                  "info`), one grid; or one scene file (.json)");
  cmd->add_option("--probs", o->probs,
                  "Folder of probability volumes (prob_*.nii.gz or fraction_*.nii.gz)");
  cmd->add_option("--mode", o->mode,
                  fusion_names(VF_FO_MATERIALS) + " (with --probs), or " +
                      fusion_names(VF_FO_CHANNELS) +
                      " (channels); default composed with --probs, else PF-OPP");
  cmd->add_option("--decision", o->decision,
                  "max, proportional, fixed, expr:EXPRESSION (e.g. 'expr:p2 > 0.3 && g1 < 40 ? 2 "
                  ": 1'; MPP: n comma-separated weights) or ranges:TABLE (inline JSON if it starts "
                  "with { or [, else a file)")
      ->capture_default_str();
  cmd->add_option("--weights", o->weights, "Fixed MPP weights, one per channel")
      ->check(in(limits::kWeight));
  cmd->add_option("--index", o->index, "Fixed OPP channel index")
      ->check(in(limits::kIndex))
      ->capture_default_str();
  cmd->add_option("--tf", o->tf_files, "Transfer-function JSON per channel (voxfuse or ParaView)");
  cmd->add_option("--material", o->materials, "NAME=r,g,b,alpha for a probability volume");
  cmd->add_option("--surface", o->surfaces,
                  "NAME=ka,kd,ks,shininess: one volume's own Phong coefficients (NAME: a tissue "
                  "with --probs, else a channel's file name without extension)");
  cmd->add_option("-o,--out", o->out, "Output image (.png, .tif, .exr with depth)")
      ->capture_default_str();
  cmd->add_option("--size", o->size, "Width and height")
      ->expected(2)
      ->check(in(limits::kImageSide))
      ->capture_default_str();
  cmd->add_option("--azimuth", o->azimuth, "Degrees about +z (0: looking along +y)")
      ->check(in(limits::kAzimuth))
      ->capture_default_str();
  cmd->add_option("--elevation", o->elevation, "Degrees above the xy plane")
      ->check(in(limits::kElevation))
      ->capture_default_str();
  cmd->add_option("--fov", o->fov, "Vertical field of view in degrees")
      ->check(in(limits::kFov))
      ->capture_default_str();
  cmd->add_option("--zoom", o->zoom, "Magnification of the fitted view")
      ->check(in(limits::kZoom))
      ->capture_default_str();
  cmd->add_option("--grid", o->grid,
                  "Channels on their own grids in one world frame are sampled there, rays "
                  "marching this reference grid (probabilities are resampled onto it): a volume "
                  "(file, name or 1-based number), finest, or mm=X; default: the finest one");
  add_interpolation_option(cmd, o->interpolation,
                           "trilinear: channels on their own grids sampled there by the ray "
                           "caster; sinc (Lanczos-3): resampled onto the reference grid first");
  add_transform_option(cmd, o->transforms);
  add_same_frame_flag(cmd, o->same_frame);
  cmd->add_option("--fit", o->fit,
                  "What the fitted view frames: occupied (where some sample may be visible) or "
                  "grid (the whole voxel grid)")
      ->check(CLI::IsMember({"occupied", "grid"}))
      ->capture_default_str();
  cmd->add_option("--step", o->step, "Sample spacing in voxels")
      ->check(in(limits::kStep))
      ->capture_default_str();
  cmd->add_option("--iso", o->iso, "Surface value of each probability (--mode iso)")
      ->check(in(limits::kRenderIso))
      ->capture_default_str();
  cmd->add_flag("--ortho", o->ortho, "Orthographic camera");
  cmd->add_flag("--no-shading", o->no_shading, "Emission + absorption only (no Phong)");
  cmd->add_flag("--no-early", o->no_early, "Disable early ray termination");
  cmd->add_option("--shading", o->shading, "phong, emission-absorption, emission or hybrid")
      ->capture_default_str();
  cmd->add_flag("--grey", o->grey, "Value shading: grey levels instead of the colour table");
  cmd->add_option("--depth-cue", o->depth_cue, "Depth cueing strength in [0, 1] (0: off)")
      ->check(in(limits::kDepthCue))
      ->capture_default_str();
  cmd->add_option("--attenuation", o->attenuation, "a b c of 1 / (a + b d + c d^2), d in mm")
      ->expected(3)
      ->check(in(limits::kAttenuation));
  cmd->add_option("--point-light", o->point_light,
                  "The light as a point at x y z mm in the camera frame (z toward the viewer)")
      ->expected(3)
      ->check(in(limits::kPosition));
  cmd->add_option("--gradient", o->gradient, "sobel, central, forward or backward")
      ->capture_default_str();
  cmd->add_flag("--gradient-on-the-fly", o->gradient_otf,
                "Gradients per sample from neighbours (no gradient volumes)");
  cmd->add_flag("--gradient-norm", o->gradient_norm,
                "Channels: one gradient of the norm, not one per channel");
  cmd->add_option("--sampling", o->sampling,
                  "Trilinear samples from buffers or 3D images: auto (images on GPUs, buffers "
                  "on CPUs), buffers or images")
      ->capture_default_str();
  cmd->add_option("--turntable", o->turntable,
                  "Render N frames 360/N degrees apart in azimuth into -o (a folder, default "
                  "turntable/) as frame_000.png ...")
      ->check(in(limits::kTurntable));
  auto* preview = cmd->add_option("--preview", o->preview,
                                  "First a preview at 1/F resolution (2 or 4; default 2) with a "
                                  "doubled step, written beside -o as NAME_preview.EXT; both "
                                  "times are reported")
                      ->expected(0, 1);
  cmd->callback([o, cmd, preview, &g] {
    // CLI11 stores 0 for an option given without its optional value.
    const bool bare = o->preview.empty() || o->preview[0] == 0;
    o->preview_factor = preview->count() > 0 ? (bare ? 2 : o->preview[0]) : 0;
    o->out_given = cmd->get_option("--out")->count() > 0;
    o->channel_only_given.clear();
    for (const char* name :
         {"--probs",         "--mode",        "--decision",  "--weights",
          "--index",         "--tf",          "--material",  "--surface",
          "--size",          "--azimuth",     "--elevation", "--fov",
          "--zoom",          "--step",        "--ortho",     "--no-shading",
          "--no-early",      "--shading",     "--grey",      "--depth-cue",
          "--attenuation",   "--point-light", "--gradient",  "--gradient-on-the-fly",
          "--gradient-norm", "--sampling",    "--fit",       "--grid",
          "--interpolation", "--same-frame",  "--transform"})
      if (cmd->get_option(name)->count() > 0) o->channel_only_given.push_back(name);
    run(*o, g);
  });
}

}  // namespace voxfuse::cli
