// `voxfuse demo`: the main job on the built-in scene. Writes the kidney phantom, a montage
// of its three phases and its ground truth coloured per tissue (the first paper's Eq. 2),
// and a ray-cast volume rendering of the classification's probabilities, composed (Eq. 7).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cli/commands.hpp"
#include "cli/phantom_classes.hpp"
#include "cli/phantom_options.hpp"
#include "voxfuse/classify.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/progress.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/slices.hpp"

namespace voxfuse::cli {
namespace {

// The paper's tissue colours: fat red, cortex green, medulla blue, collecting system white.
const std::array<float, 3> kTissueColour[kPhantomTissues] = {
    {0, 0, 0}, {0.9f, 0.15f, 0.1f}, {0.1f, 0.8f, 0.2f}, {0.15f, 0.3f, 1.0f}, {1, 1, 1}};

// Channels first, then the tissue fractions, as planar floats for one upload.
std::vector<float> planar_properties(const Phantom& ph) {
  std::vector<const Volume*> props;
  for (const auto& c : ph.study.channels) props.push_back(&c);
  for (const auto& fr : ph.fractions) props.push_back(&fr);
  return planar_floats(props);
}

// Only property k coloured, grey, with a CT window in HU.
SliceStyle channel_style(int props, int k) {
  SliceStyle s;
  s.colours.assign(props, {0, 0, 0});
  s.windows.assign(props, {0, 1});
  s.colours[k] = {1, 1, 1};
  s.windows[k] = {-200, 350};
  return s;
}

SliceStyle truth_style(int props, int first_fraction) {
  SliceStyle s;
  s.colours.assign(props, {0, 0, 0});
  s.windows.assign(props, {0, 1});
  for (int t = 0; t < kPhantomTissues; ++t) s.colours[first_fraction + t] = kTissueColour[t];
  return s;
}

// Tissue probabilities (planar, one volume per tissue incl. background) rendered with the
// first paper's composed colour and opacity and Phong shading, from the front left and above.
// Like `voxfuse render --probs`, only the visible tissues are uploaded (background and fat are
// transparent); `shown` gets their names.
RenderStats render_probabilities(std::shared_ptr<Device> device, const Phantom& ph,
                                 const std::vector<float>& probs, const std::string& png,
                                 std::vector<std::string>& shown) {
  shown.clear();
  for (int t = 0; t < kPhantomTissues; ++t) shown.push_back(phantom_tissue_name(t));
  RenderSettings st;
  st.materials = phantom_materials();
  drop_transparent(shown, st.materials);
  const int64_t G = ph.study.grid.voxels();
  std::vector<float> planar;
  for (const auto& name : shown)
    for (int t = 0; t < kPhantomTissues; ++t)
      if (name == phantom_tissue_name(t))
        planar.insert(planar.end(), probs.begin() + t * G, probs.begin() + (t + 1) * G);
  VolumeRenderer renderer(std::move(device), ph.study.grid, planar, int(shown.size()));
  st.width = st.height = 448;
  st.camera.azimuth_deg = 35;
  st.camera.elevation_deg = 20;
  st.background = {0.08f, 0.08f, 0.08f, 1};
  write_image(png, renderer.render(st));
  return renderer.last_stats();
}

}  // namespace

void add_demo(CLI::App& app, Globals& g) {
  auto* cmd = app.add_subcommand(
      "demo", "The main job on the built-in kidney CT phantom: writes it and a picture of it");
  auto o = std::make_shared<PhantomOptions>();
  o->out = "voxfuse-demo";
  add_phantom_options(cmd, *o);
  cmd->callback([o, &g] {
    Progress progress("demo", 6, g.quiet);
    progress.step("opening the OpenCL device");  // first, so a bad --device fails at once
    auto device = Device::open(g.device);
    progress.step("generating the kidney phantom");
    const Phantom ph = make_phantom(o->params);
    progress.step("writing NIfTI files");
    const std::string phantom_dir = o->out + "/phantom";
    const auto files = write_phantom(ph, phantom_dir);

    // Classify the three phases into the four tissues inside the mask (fat and kidney).
    progress.step("classifying on " + device->info().name);
    const Classification cls = classify(*device, ph.study, phantom_classify_options(ph));
    const std::vector<int> tissue = match_tissues(cls, ph);
    std::vector<std::string> class_names;
    for (int k = 0; k < cls.classes; ++k) class_names.push_back(phantom_tissue_name(tissue[k]));
    write_classification(*device, cls, o->out + "/classes", class_names);
    std::vector<float> labels(cls.grid.voxels());
    for (int64_t i = 0; i < cls.grid.voxels(); ++i)
      labels[i] = cls.labels.bytes[i] ? tissue[cls.labels.bytes[i] - 1] : 0;
    const Volume matched = Volume::from_float_as(cls.grid, labels, DataType::U8);

    progress.step("rendering slices");
    // Properties: the channels, the true fractions, then the probabilities in tissue order.
    const int channels = static_cast<int>(ph.study.channels.size());
    const int props = channels + 2 * kPhantomTissues;
    std::vector<float> planar = planar_properties(ph);
    const int64_t G = cls.grid.voxels();
    std::vector<float> probs(static_cast<size_t>(G) * kPhantomTissues, 0.0f);
    for (int k = 0; k < cls.classes; ++k)
      std::copy_n(&cls.probabilities[k * G], G, &probs[tissue[k] * G]);
    planar.insert(planar.end(), probs.begin(), probs.end());
    SliceRenderer slices(device, ph.study.grid, planar, props);
    // Twice the finest spacing's resolution, so the tiles are large enough to read.
    const auto& sp = ph.study.grid.spacing;
    const double pixel_mm = 0.5 * std::min({sp[0], sp[1], sp[2]});
    std::vector<Image> tiles;
    for (int c = 0; c < channels; ++c)
      tiles.push_back(
          slices.render(channel_style(props, c), mid_slice(ph.study.grid, Axis::Axial, pixel_mm)));
    for (int first : {channels, channels + kPhantomTissues})
      for (Axis a : {Axis::Axial, Axis::Coronal, Axis::Sagittal})
        tiles.push_back(
            slices.render(truth_style(props, first), mid_slice(ph.study.grid, a, pixel_mm)));
    std::vector<std::string> legend;
    std::vector<std::array<float, 3>> colours;
    for (int t = 1; t < kPhantomTissues; ++t) {
      legend.push_back(phantom_tissue_name(t));
      colours.push_back(kTissueColour[t]);
    }
    const Image montage = add_legend(tile_images(tiles, channels), legend, colours);
    const std::string png = o->out + "/demo.png";
    write_image(png, montage);
    progress.step("ray casting the classification (composed colour and opacity)");
    const std::string render_png = o->out + "/demo_render.png";
    std::vector<std::string> shown;
    const RenderStats stats = render_probabilities(device, ph, probs, render_png, shown);
    progress.done();
    std::printf(
        "voxfuse demo: wrote %s (rows: the three phases; ground truth; classification, each "
        "axial, coronal, sagittal)\n",
        png.c_str());
    std::printf("voxfuse demo: classification (K=%d, %d iterations, %.2f s) in %s/classes/, Dice:",
                cls.classes, cls.iterations, cls.seconds.at("em"), o->out.c_str());
    for (int t = 1; t < kPhantomTissues; ++t)
      std::printf(" %s %.3f", phantom_tissue_name(t), dice(matched, ph.labels, t));
    std::printf("\n");
    std::string tissues;
    for (const auto& t : shown) tissues += (tissues.empty() ? "" : ", ") + t;
    std::printf(
        "voxfuse demo: wrote %s (the classification ray-cast, composed: %s; 448x448, %.0f ms, "
        "%.1f Msamples)\n",
        render_png.c_str(), tissues.c_str(), stats.ms, stats.samples * 1e-6);
    std::printf("voxfuse demo: phantom volumes (%zu NIfTI files) in %s/, device %s\n", files.size(),
                phantom_dir.c_str(), device->describe().c_str());
  });
}

}  // namespace voxfuse::cli
