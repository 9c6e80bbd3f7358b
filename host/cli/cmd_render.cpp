// `voxfuse render`: ray-casts aligned channels (fusion methods, with per-channel transfer
// functions) or tissue probabilities (--probs, the first paper's modes) into a PNG or EXR.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>

#include "cli/commands.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/progress.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::cli {
namespace {

namespace fs = std::filesystem;

struct RenderOptions {
  std::vector<std::string> channels, tf_files, materials;
  std::string probs, mode = "composed", decision = "max", out = "render.png";
  std::vector<int> size = {512, 512};
  std::vector<float> weights;
  int index = 0;
  double azimuth = 30, elevation = 15, fov = 30, zoom = 1;
  float step = 0.5f, iso = 0.5f;
  bool ortho = false, no_shading = false, no_early = false;
};

// Probability volumes in DIR: prob_*, probability_* or fraction_* NIfTIs, in name order.
std::vector<std::string> probability_files(const std::string& dir) {
  if (!fs::is_directory(dir)) throw Error(dir + ": --probs is not a folder");
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    const bool nii = n.size() > 4 && (n.find(".nii") != std::string::npos);
    if (nii && (n.rfind("prob", 0) == 0 || n.rfind("fraction_", 0) == 0))
      out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  if (out.empty()) throw Error(dir + ": no prob_*.nii[.gz] or fraction_*.nii[.gz] files");
  return out;
}

// The tissue a probability file holds: its stem after the prefix ("fraction_cortex" -> cortex).
std::string tissue_of(const std::string& path) {
  std::string n = fs::path(path).filename().string();
  n = n.substr(0, n.find(".nii"));
  const auto us = n.find('_');
  return us == std::string::npos ? n : n.substr(us + 1);
}

// Materials: --material NAME=r,g,b,a wins, then the phantom's tissues, then a palette.
std::vector<Material> pick_materials(const std::vector<std::string>& files,
                                     const std::vector<std::string>& given) {
  std::map<std::string, Material> named;
  for (const auto& g : given) {
    Material m;
    char name[128];
    if (std::sscanf(g.c_str(), "%127[^=]=%f,%f,%f,%f", name, &m.colour[0], &m.colour[1],
                    &m.colour[2], &m.opacity) != 5)
      throw Error("--material \"" + g + "\": expected NAME=r,g,b,alpha");
    named[name] = m;
  }
  const auto ph = phantom_materials();
  const std::array<float, 3> palette[] = {{1, 0.3f, 0.2f}, {0.2f, 0.9f, 0.3f}, {0.3f, 0.5f, 1},
                                          {1, 0.9f, 0.3f}, {0.9f, 0.4f, 1},    {0.3f, 1, 1}};
  std::vector<Material> out;
  for (size_t k = 0; k < files.size(); ++k) {
    const std::string t = tissue_of(files[k]);
    int phantom_index = -1;
    for (int i = 0; i < kPhantomTissues; ++i)
      if (t == phantom_tissue_name(i)) phantom_index = i;
    if (named.count(t))
      out.push_back(named[t]);
    else if (phantom_index >= 0)
      out.push_back(ph[phantom_index]);
    else
      out.push_back({palette[k % 6], t == "background" ? 0.0f : 0.2f});
  }
  return out;
}

// A default TF for a channel: transparent below its median non-zero value, rising to
// opacity 0.2 at its 99th percentile, in the channel's palette hue.
TransferFunction default_tf(const Volume& v, int k) {
  std::vector<float> f = v.to_float();
  f.erase(std::remove(f.begin(), f.end(), 0.0f), f.end());
  if (f.empty()) f = {0, 1};
  std::sort(f.begin(), f.end());
  const float lo = f[f.size() / 2], hi = std::max(f[f.size() * 99 / 100], lo + 1e-3f);
  const std::array<float, 3> hue[] = {{1, 0.85f, 0.7f}, {0.3f, 1, 0.4f}, {0.35f, 0.5f, 1}};
  const auto& h = hue[k % 3];
  return {{{lo, {h[0], h[1], h[2], 0}}, {hi, {h[0], h[1], h[2], 0.2f}}}};
}

void run(const RenderOptions& o, const Globals& g) {
  if (o.channels.empty() && o.probs.empty())
    throw Error("render: give channel volumes, --probs DIR, or both");
  if (o.size.size() != 2 || o.size[0] < 1 || o.size[1] < 1)
    throw Error("render: --size takes two positive numbers");
  RenderSettings st;
  st.fusion = parse_fusion(o.mode);
  st.decision = parse_decision(o.decision);
  st.width = o.size[0];
  st.height = o.size[1];
  st.camera.azimuth_deg = o.azimuth;
  st.camera.elevation_deg = o.elevation;
  st.camera.fov_deg = o.fov;
  st.camera.zoom = o.zoom;
  st.camera.orthographic = o.ortho;
  st.step_vox = o.step;
  st.iso = o.iso;
  st.shading = !o.no_shading;
  if (o.no_early) st.term_alpha = 2;
  st.weights = o.weights;
  st.fixed_index = o.index;
  const bool materials = is_material_mode(st.fusion);
  if (materials && o.probs.empty())
    throw Error(std::string("render: mode ") + fusion_name(st.fusion) + " needs --probs DIR");
  if (!materials && o.channels.empty())
    throw Error(std::string("render: mode ") + fusion_name(st.fusion) + " needs channel volumes");
  Progress progress("render", 3, g.quiet);
  progress.step("opening the OpenCL device");
  auto device = Device::open(g.device);
  progress.step("reading volumes");
  // Channels and probabilities are read as one study, so they must share one grid.
  std::vector<std::string> files = o.channels;
  std::vector<std::string> probs;
  if (!o.probs.empty()) probs = probability_files(o.probs);
  files.insert(files.end(), probs.begin(), probs.end());
  const Study study = load_study(files);
  const size_t first = materials ? o.channels.size() : 0;
  const size_t count = materials ? probs.size() : o.channels.size();
  std::vector<float> planar;
  for (size_t k = first; k < first + count; ++k) {
    const auto f = study.channels[k].to_float();
    planar.insert(planar.end(), f.begin(), f.end());
  }
  if (materials) {
    st.materials = pick_materials(probs, o.materials);
  } else {
    if (!o.tf_files.empty() && o.tf_files.size() != count)
      throw Error("render: " + std::to_string(o.tf_files.size()) + " --tf files for " +
                  std::to_string(count) + " channels");
    for (size_t k = 0; k < count; ++k)
      st.tfs.push_back(o.tf_files.empty() ? default_tf(study.channels[k], int(k))
                                          : read_transfer_function(o.tf_files[k]));
    st.study_tf = st.tfs[0];
  }
  progress.step("rendering on " + device->info().name);
  VolumeRenderer renderer(device, study.grid, planar, int(count));
  const Image img = renderer.render(st);
  write_image(o.out, img);
  progress.done();
  std::printf("voxfuse render: wrote %s (%dx%d, %s, %.0f ms, %.1f Msamples)\n", o.out.c_str(),
              img.width, img.height, fusion_name(st.fusion), renderer.last_stats().ms,
              renderer.last_stats().samples * 1e-6);
}

}  // namespace

void add_render(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "render", "Ray-cast aligned channels or tissue probabilities into a PNG or EXR image");
  auto o = std::make_shared<RenderOptions>();
  cmd->add_option("channels", o->channels, "Channel volumes (NIfTI or raw), one grid");
  cmd->add_option("--probs", o->probs,
                  "Folder of probability volumes (prob_*.nii.gz or fraction_*.nii.gz)");
  cmd->add_option("--mode", o->mode,
                  "composed, gradient, class, iso (with --probs), or PF-OPP, PF-MPP, P&GF-OPP, "
                  "P&GF-MPP, MF-OPP, MF-MPP, SF-MPP, CF-OPP, CF-MPP (channels)")
      ->capture_default_str();
  cmd->add_option("--decision", o->decision, "max, proportional or fixed")->capture_default_str();
  cmd->add_option("--weights", o->weights, "Fixed MPP weights, one per channel");
  cmd->add_option("--index", o->index, "Fixed OPP channel index")->capture_default_str();
  cmd->add_option("--tf", o->tf_files, "Transfer-function JSON per channel (voxfuse or ParaView)");
  cmd->add_option("--material", o->materials, "NAME=r,g,b,alpha for a probability volume");
  cmd->add_option("-o,--out", o->out, "Output image (.png, .tif, .exr with depth)")
      ->capture_default_str();
  cmd->add_option("--size", o->size, "Width and height")->expected(2)->capture_default_str();
  cmd->add_option("--azimuth", o->azimuth, "Degrees about +z (0: looking along +y)")
      ->capture_default_str();
  cmd->add_option("--elevation", o->elevation, "Degrees above the xy plane")->capture_default_str();
  cmd->add_option("--fov", o->fov, "Vertical field of view in degrees")->capture_default_str();
  cmd->add_option("--zoom", o->zoom, "Magnification of the fitted view")->capture_default_str();
  cmd->add_option("--step", o->step, "Sample spacing in voxels")->capture_default_str();
  cmd->add_option("--iso", o->iso, "Surface value of each probability (--mode iso)")
      ->capture_default_str();
  cmd->add_flag("--ortho", o->ortho, "Orthographic camera");
  cmd->add_flag("--no-shading", o->no_shading, "Emission + absorption only (no Phong)");
  cmd->add_flag("--no-early", o->no_early, "Disable early ray termination");
  cmd->callback([o, &g] { run(*o, g); });
}

}  // namespace voxfuse::cli
