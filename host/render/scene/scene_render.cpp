// The scene renderer: one VolumeRenderer per cluster, each cluster's settings from the scene's
// inherited levels, the clusters composited by depth into one image.
#include <algorithm>
#include <array>
#include <limits>
#include <memory>
#include <numeric>
#include <string>
#include <vector>

#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/resample.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse {
namespace {

// The surfaces of the materials drop_transparent keeps (the visible ones, or every one when
// none is), in the same order; none (the shading's) when the cluster lists none per material.
std::vector<Surface> visible_surfaces(const SceneCluster& c) {
  std::vector<Surface> out;
  if (c.surfaces.size() != c.materials.size()) return out;
  for (size_t k = 0; k < c.materials.size(); ++k)
    if (c.materials[k].opacity > 0) out.push_back(c.surfaces[k]);
  return out.empty() ? c.surfaces : out;
}

// Which of the materials drop_transparent keeps take their opacity from their depth: those
// the cluster marks, none when no material is visible (nothing renders then).
std::vector<bool> visible_grading(const SceneCluster& c) {
  std::vector<bool> out;
  for (size_t k = 0; k < c.materials.size(); ++k)
    if (c.materials[k].opacity > 0) out.push_back(k < c.depth_graded.size() && c.depth_graded[k]);
  if (out.empty()) out.assign(c.materials.size(), false);
  return out;
}

// "scene.json: clusters[0]: " before a cluster's errors; nothing in a scene without a path.
std::string where(const Scene& scene, const SceneCluster& c) {
  std::string w = scene.path.empty() ? "" : scene.path + ": ";
  return c.path.empty() ? w : w + c.path + ": ";
}

// Whether some material's surface differs from the settings' shading coefficients.
bool own_surfaces(const RenderSettings& st) {
  return std::any_of(st.surfaces.begin(), st.surfaces.end(), [&](const Surface& k) {
    return k.ka != st.ka || k.kd != st.kd || k.ks != st.ks || k.shininess != st.shininess;
  });
}

}  // namespace

Image composite_by_depth(const std::vector<const Image*>& layers, const std::array<float, 4>& bg) {
  if (layers.empty()) throw Error("composite: no layers");
  Image out;
  out.width = layers[0]->width;
  out.height = layers[0]->height;
  for (const Image* l : layers)
    if (l->width != out.width || l->height != out.height)
      throw Error("composite: layers of different sizes");
  const size_t npx = size_t(out.width) * out.height;
  const float inf = std::numeric_limits<float>::infinity();
  out.rgba.resize(npx * 4);
  out.depth.assign(npx, inf);
  std::vector<size_t> order(layers.size());
  for (size_t p = 0; p < npx; ++p) {
    auto depth = [&](size_t i) { return layers[i]->depth.empty() ? inf : layers[i]->depth[p]; };
    std::iota(order.begin(), order.end(), 0);
    // Back to front: the farthest first; ties keep the scene's cluster order.
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t a, size_t b) { return depth(a) > depth(b); });
    float r = bg[0] * bg[3], g = bg[1] * bg[3], b = bg[2] * bg[3], a = bg[3];
    for (size_t i : order) {
      const float* c = &layers[i]->rgba[p * 4];
      const float la = c[3];
      r = c[0] * la + r * (1 - la);
      g = c[1] * la + g * (1 - la);
      b = c[2] * la + b * (1 - la);
      a = la + a * (1 - la);
      out.depth[p] = std::min(out.depth[p], depth(i));
    }
    const float inv = a > 0 ? 1 / a : 0;
    out.rgba[p * 4 + 0] = std::clamp(r * inv, 0.0f, 1.0f);
    out.rgba[p * 4 + 1] = std::clamp(g * inv, 0.0f, 1.0f);
    out.rgba[p * 4 + 2] = std::clamp(b * inv, 0.0f, 1.0f);
    out.rgba[p * 4 + 3] = std::clamp(a, 0.0f, 1.0f);
  }
  return out;
}

// The cluster's volumes on their own grids, the objects' transforms composed in, then the
// cluster's.
Study cluster_volumes(const SceneCluster& c, const std::vector<std::string>& files) {
  GridOptions grids;
  grids.same_frame = c.same_frame;
  for (size_t i = 0; i < files.size(); ++i)  // an object's transform, where it is among files
    for (const SceneObject& o : c.objects)
      if (o.file == files[i] && !o.transform.empty()) {
        grids.transforms.push_back(
            VolumeTransform{std::to_string(i + 1), o.transform, o.transform_reference});
        break;
      }
  grids.transforms.insert(grids.transforms.end(), c.transforms.begin(), c.transforms.end());
  return load_study_on_grids(files, "", StudyOptions{}, grids);
}

RayGrid ray_grid(Device& device, Study& study, bool materials, Interpolation method,
                 const std::string& spec) {
  RayGrid out;
  const bool own = on_own_grids(study);
  out.per_volume = own && !materials && method == Interpolation::Trilinear;
  out.reference = own || !spec.empty() ? reference_grid(study, spec) : study.grid;
  if (!out.per_volume && (own || !spec.empty())) {
    study = resample_study(device, study, out.reference, method);
    out.resampled = true;
  }
  return out;
}

// Every volume on the reference grid (or `onto`), for the viewer's slices.
Study cluster_study(Device& device, const SceneCluster& c, const std::vector<std::string>& files,
                    const Grid* onto) {
  Study study = cluster_volumes(c, files);
  if (onto || on_own_grids(study) || !c.grid.empty())
    study = resample_study(device, study, onto ? *onto : reference_grid(study, c.grid),
                           parse_interpolation(c.interpolation));
  return study;
}

struct SceneRenderer::Impl {
  Scene scene;
  std::vector<std::unique_ptr<VolumeRenderer>> renderers;
  std::vector<RenderSettings> base;   // per cluster, at the cluster's full size
  std::vector<std::string> uploaded;  // per cluster: what its renderer holds (volume_key)
  std::vector<std::vector<TransferFunction>> default_tfs;  // per cluster, per object
  // Per cluster, its visible materials (material modes) with the opacities graded by depth
  // where marked.
  std::vector<std::vector<Material>> graded;
  std::vector<RayGrid> grids;  // per cluster
};

namespace {

// The volumes a cluster uploads (its objects' files, or its visible materials' probability
// files) and, for material modes, the materials left after dropping the transparent ones.
std::vector<std::string> cluster_files(const SceneCluster& c, std::vector<Material>* mats) {
  std::vector<std::string> files, prob_files = c.prob_files;
  *mats = c.materials;
  if (is_material_mode(c.fusion)) {
    drop_transparent(prob_files, *mats);  // neither read nor uploaded
    return prob_files;
  }
  for (const auto& o : c.objects) files.push_back(o.file);
  return files;
}

// The volumes a cluster reads: those it renders (cluster_files), after the objects' when it
// reads objects and probabilities as one study (every prob file in the channel modes, the
// visible ones in the material modes). *first: where the rendered ones start.
std::vector<std::string> read_files(const SceneCluster& c, size_t* first) {
  std::vector<Material> mats;
  std::vector<std::string> files = cluster_files(c, &mats);
  *first = 0;
  if (!c.one_study) return files;
  if (!is_material_mode(c.fusion)) {
    files.insert(files.end(), c.prob_files.begin(), c.prob_files.end());
    return files;
  }
  std::vector<std::string> all;
  for (const auto& o : c.objects) all.push_back(o.file);
  *first = all.size();
  all.insert(all.end(), files.begin(), files.end());
  return all;
}

std::string volume_key(const SceneCluster& c) {
  size_t first = 0;
  std::string key = is_material_mode(c.fusion) ? "materials" : "channels";
  for (const auto& f : read_files(c, &first)) key += "\n" + f;
  key += "\nfrom " + std::to_string(first);
  if (!is_material_mode(c.fusion) || c.one_study)
    for (const auto& o : c.objects) key += "\n" + o.transform + "," + o.transform_reference;
  for (const auto& t : c.transforms) key += "\n" + t.volume + "=" + t.file + "," + t.reference;
  key += "\ngraded ";
  for (const bool g : visible_grading(c)) key += g ? "1" : "0";
  return key + "\n" + c.grid + "\n" + c.interpolation + (c.same_frame ? "\nsame frame" : "");
}

// A cluster's render settings at its full size.
RenderSettings cluster_settings(const Scene& scene, const SceneCluster& c,
                                const std::vector<TransferFunction>& default_tfs,
                                const std::vector<Material>& graded) {
  const bool materials = is_material_mode(c.fusion);
  std::vector<Material> mats;
  cluster_files(c, &mats);
  RenderSettings st;
  st.fusion = c.fusion;
  st.decision = c.decision;
  st.weights = c.weights;
  st.fixed_index = c.fixed_index;
  st.expression = c.expression;
  st.ranges = c.ranges;
  st.camera = c.view.camera;
  st.lights = c.view.lights;
  st.shading = true;
  st.model = c.view.shading.model;
  st.hybrid_gradient = c.view.shading.hybrid_gradient;
  st.grey_value = c.view.shading.grey_value;
  st.depth_cue = c.view.shading.depth_cue;
  st.cue_near_mm = c.view.shading.cue_near_mm;
  st.cue_far_mm = c.view.shading.cue_far_mm;
  st.attenuation = c.view.shading.attenuation;
  st.gradient = c.view.prefs.gradient;
  st.gradient_on_the_fly = c.view.prefs.gradient_on_the_fly;
  st.gradient_of_norm = c.view.prefs.gradient_of_norm;
  st.ka = c.view.shading.ka;
  st.kd = c.view.shading.kd;
  st.ks = c.view.shading.ks;
  st.shininess = c.view.shading.shininess;
  st.step_vox = c.view.prefs.step_vox;
  st.term_alpha = c.view.prefs.term_alpha;
  st.skip_empty = c.view.prefs.skip_empty;
  st.sampling = c.view.prefs.sampling;
  st.ref_mm = c.view.prefs.ref_mm;
  st.depth_alpha = c.view.prefs.depth_alpha;
  st.background = {0, 0, 0, 0};  // layers are composited over the scene's background
  st.iso = c.iso;
  if (materials) {
    st.materials = mats;
    const std::vector<bool> by_depth = visible_grading(c);
    for (size_t k = 0; k < mats.size(); ++k)
      if (by_depth[k]) st.materials[k].opacity = graded.at(k).opacity;
    st.surfaces = visible_surfaces(c);
  } else {
    for (const auto& o : c.objects) st.surfaces.push_back(o.surface);
    bool constant = false;
    for (const auto& o : c.objects) constant = constant || o.constant_opacity >= 0;
    for (size_t k = 0; constant && k < c.objects.size(); ++k)
      st.constant_opacity.push_back(c.objects[k].constant_opacity);
    for (size_t k = 0; k < c.objects.size(); ++k)
      st.tfs.push_back(c.objects[k].tf ? *c.objects[k].tf : default_tfs.at(k));
    st.study_tf = c.study_tf ? *c.study_tf : st.tfs[0];
  }
  if (!own_surfaces(st)) st.surfaces.clear();  // the shading's (checked as before)
  st.width = c.viewport ? c.viewport->width : scene.width;
  st.height = c.viewport ? c.viewport->height : scene.height;
  return st;
}

}  // namespace

SceneRenderer::SceneRenderer(std::shared_ptr<Device> device, const Scene& scene)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.scene = scene;
  for (const SceneCluster& c : scene.clusters) {
    const bool materials = is_material_mode(c.fusion);
    std::vector<Material> mats;
    const size_t count = cluster_files(c, &mats).size();
    size_t first = 0;
    const std::vector<std::string> files = read_files(c, &first);
    // Channels on their own grids are sampled there, the rest resampled (ray_grid).
    Study study;
    RayGrid grid;
    try {
      study = cluster_volumes(c, files);
      grid = ray_grid(*device, study, materials, parse_interpolation(c.interpolation), c.grid);
    } catch (const Error& e) {
      if (where(scene, c).empty()) throw;
      throw Error(where(scene, c) + e.what());
    }
    std::vector<TransferFunction> tfs;
    if (materials) {
      const std::vector<float> planar = planar_floats(study.channels, first, count);
      grade_opacities_by_depth(study.grid, planar.data(), int(count), visible_grading(c), &mats);
      m.renderers.push_back(
          std::make_unique<VolumeRenderer>(device, study.grid, planar, int(count)));
    } else {
      for (size_t k = 0; k < c.objects.size(); ++k)
        tfs.push_back(default_transfer_function(study.channels[k], int(k), &grid.reference));
      m.renderers.push_back(std::make_unique<VolumeRenderer>(
          device, grid.per_volume ? grid.reference : study.grid,
          std::vector<Volume>(study.channels.begin(), study.channels.begin() + count)));
    }
    m.base.push_back(cluster_settings(scene, c, tfs, mats));
    m.default_tfs.push_back(std::move(tfs));
    m.graded.push_back(std::move(mats));
    m.grids.push_back(grid);
    m.uploaded.push_back(volume_key(c));
  }
}

bool SceneRenderer::update(const Scene& scene) {
  Impl& m = *impl_;
  if (scene.clusters.size() != m.scene.clusters.size()) return false;
  for (size_t i = 0; i < scene.clusters.size(); ++i)
    if (volume_key(scene.clusters[i]) != m.uploaded[i]) return false;
  for (size_t i = 0; i < scene.clusters.size(); ++i)
    m.base[i] = cluster_settings(scene, scene.clusters[i], m.default_tfs[i], m.graded[i]);
  m.scene = scene;
  return true;
}

SceneRenderer::~SceneRenderer() = default;

const RayGrid& SceneRenderer::grid(size_t cluster) const {
  return impl_->grids.at(cluster);
}

RenderSettings SceneRenderer::settings(size_t i, const SceneRenderOptions& o) const {
  RenderSettings st = frame_settings(impl_->base.at(i), o);
  const Impl& m = *impl_;
  if (st.camera.fit != CameraFit::Occupied || m.scene.clusters[i].viewport) return st;
  // Clusters composited into the whole frame must look through one camera.
  size_t shared = 0;
  for (size_t j = 0; j < m.scene.clusters.size(); ++j)
    shared += !m.scene.clusters[j].viewport && m.base[j].camera.fit == CameraFit::Occupied;
  if (shared < 2) return st;
  if (const auto f = occupied_sphere(i)) {
    st.camera.fit = CameraFit::Sphere;
    st.camera.fit_sphere = *f;
  } else {
    st.camera.fit = CameraFit::Grid;
  }
  return st;
}

std::optional<std::array<double, 4>> SceneRenderer::occupied_sphere(size_t i) const {
  const Impl& m = *impl_;
  const auto own = [&](size_t j) { return m.renderers.at(j)->occupied_sphere(m.base.at(j)); };
  if (m.scene.clusters.at(i).viewport) return own(i);
  // The smallest sphere around the spheres of the clusters that share the frame.
  std::optional<std::array<double, 4>> out;
  for (size_t j = 0; j < m.scene.clusters.size(); ++j) {
    if (m.scene.clusters[j].viewport || m.base[j].camera.fit != CameraFit::Occupied) continue;
    const auto b = own(j);
    if (!b) continue;
    if (!out) {
      out = b;
      continue;
    }
    auto& a = *out;
    const double d = std::hypot((*b)[0] - a[0], (*b)[1] - a[1], (*b)[2] - a[2]);
    if (d + (*b)[3] <= a[3]) continue;  // b lies inside a
    if (d + a[3] <= (*b)[3]) {          // a inside b
      a = *b;
      continue;
    }
    const double r = (d + a[3] + (*b)[3]) / 2, t = (r - a[3]) / d;
    for (int k = 0; k < 3; ++k) a[k] += ((*b)[k] - a[k]) * t;
    a[3] = r;
  }
  return out;
}

RenderSettings frame_settings(RenderSettings st, const SceneRenderOptions& o) {
  const int ds = std::max(1, o.downscale);
  st.width = std::max(1, st.width / ds);
  st.height = std::max(1, st.height / ds);
  if (ds > 1) st.step_vox *= 2;
  st.camera = turntable_camera(st.camera, o.frame, o.frames);
  return st;
}

Image SceneRenderer::render(const SceneRenderOptions& o) {
  Impl& m = *impl_;
  const int ds = std::max(1, o.downscale);
  stats_ = {};
  std::vector<Image> full;
  std::vector<std::pair<size_t, Image>> inset;
  const auto& bg = m.scene.view.prefs.background;
  // A lone cluster filling the frame over a black background is rendered straight onto it:
  // the picture its layer composites to there, with one rounding fewer.
  const bool straight = m.scene.clusters.size() == 1 && !m.scene.clusters[0].viewport &&
                        bg[0] == 0 && bg[1] == 0 && bg[2] == 0;
  try {
    for (size_t i = 0; i < m.scene.clusters.size(); ++i) {
      RenderSettings st = settings(i, o);
      if (straight) st.background = bg;
      Image img = m.renderers[i]->render(st);
      stats_.ms += m.renderers[i]->last_stats().ms;
      stats_.samples += m.renderers[i]->last_stats().samples;
      stats_.images = stats_.images || m.renderers[i]->last_stats().images;
      stats_.packet = std::max(stats_.packet, m.renderers[i]->last_stats().packet);
      if (straight) return img;
      if (m.scene.clusters[i].viewport)
        inset.emplace_back(i, std::move(img));
      else
        full.push_back(std::move(img));
    }
  } catch (const Error& e) {
    if (m.scene.path.empty()) throw;
    throw Error(m.scene.path + ": " + e.what());
  }
  Image out;
  if (full.empty()) {
    out.width = std::max(1, m.scene.width / ds);
    out.height = std::max(1, m.scene.height / ds);
    Image none;
    none.width = out.width;
    none.height = out.height;
    none.rgba.assign(size_t(out.width) * out.height * 4, 0.0f);
    out = composite_by_depth({&none}, bg);
  } else {
    std::vector<const Image*> layers;
    for (const auto& f : full) layers.push_back(&f);
    out = composite_by_depth(layers, bg);
  }
  // Viewports: each cluster's own window, over its own (inherited) background, pasted on top.
  for (const auto& [i, img] : inset) {
    const Viewport& v = *m.scene.clusters[i].viewport;
    const Image win = composite_by_depth({&img}, m.scene.clusters[i].view.prefs.background);
    const int x0 = v.x / ds, y0 = v.y / ds;
    for (int y = 0; y < win.height && y0 + y < out.height; ++y)
      for (int x = 0; x < win.width && x0 + x < out.width; ++x) {
        const size_t s = size_t(y) * win.width + x, d = size_t(y0 + y) * out.width + (x0 + x);
        float* c = &out.rgba[d * 4];
        const float* w = &win.rgba[s * 4];
        const float a = w[3], ao = a + c[3] * (1 - a);
        for (int k = 0; k < 3; ++k) c[k] = ao > 0 ? (w[k] * a + c[k] * c[3] * (1 - a)) / ao : 0;
        c[3] = ao;
        out.depth[d] = win.depth[s];
      }
  }
  return out;
}

}  // namespace voxfuse
