// The viewer's scene document, the page's view applied to it, and its frames.
#include "serve/viewer.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <optional>

#include "render/raycast/raycast_setup.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/material.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::serve {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

[[noreturn]] void refuse(const std::string& path, const std::string& what) {
  throw Error("view: " + path + ": " + what);
}

void require_object(const json& j, const std::string& path) {
  if (!j.is_object()) refuse(path, "expected an object, got " + std::string(j.type_name()));
}

// Merges the keys of `patch` into `into` (objects field by field, anything else replaced).
void merge(json& into, const json& patch) {
  if (!into.is_object()) into = json::object();
  for (auto it = patch.begin(); it != patch.end(); ++it) {
    if (it.value().is_object() && into.contains(it.key()) && into[it.key()].is_object())
      merge(into[it.key()], it.value());
    else
      into[it.key()] = it.value();
  }
}

// Strings that could name a file are refused where the scene format would read one.
void no_files(const json& fusion) {
  if (fusion.contains("study_tf") && fusion["study_tf"].is_string())
    refuse("fusion.study_tf", "file names are not accepted from the page (give points inline)");
  if (fusion.contains("decision") && fusion["decision"].is_object() &&
      fusion["decision"].contains("expression")) {
    const json& e = fusion["decision"]["expression"];
    if (e.is_string() && e.get<std::string>().size() > kMaxExpression)
      refuse("fusion.decision.expression",
             "longer than " + std::to_string(kMaxExpression) + " characters");
  }
}

double since_ms(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

json absolute_paths(json scene, const std::string& base_dir) {
  auto fix = [&](json& v) {
    if (v.is_string() && !v.get<std::string>().empty())
      v = (fs::path(base_dir) / v.get<std::string>()).lexically_normal().string();
  };
  if (!scene.contains("clusters") || !scene["clusters"].is_array()) return scene;
  for (auto& c : scene["clusters"]) {
    if (!c.is_object()) continue;
    if (c.contains("probabilities")) fix(c["probabilities"]);
    if (c.contains("objects") && c["objects"].is_array())
      for (auto& o : c["objects"]) {
        if (!o.is_object()) continue;
        if (o.contains("file")) fix(o["file"]);
        if (o.contains("tf") && o["tf"].is_string()) fix(o["tf"]);
      }
    if (c.contains("fusion") && c["fusion"].is_object() && c["fusion"].contains("study_tf") &&
        c["fusion"]["study_tf"].is_string())
      fix(c["fusion"]["study_tf"]);
  }
  if (scene.contains("output") && scene["output"].is_object()) scene["output"].erase("file");
  return scene;
}

json channels_scene(const std::vector<std::string>& channels, const std::string& probs) {
  json cluster = {{"name", "study"}};
  for (const auto& c : channels) {
    json o = {{"file", fs::absolute(c).lexically_normal().string()}};
    o["name"] = fs::path(c).filename().string();
    cluster["objects"].push_back(o);
  }
  if (!probs.empty()) {
    cluster["probabilities"] = fs::absolute(probs).lexically_normal().string();
    // The palette's materials graded by depth, as `voxfuse render --probs` grades them, and
    // written out so the page's panel and saved scenes hold them.
    const std::vector<std::string> files = probability_files(probs);
    std::vector<Material> mats;
    std::vector<bool> graded;
    std::vector<float> planar;
    Grid g;
    bool same = true;  // else rendering refuses the volumes, saying why
    for (size_t k = 0; k < files.size() && same; ++k) {
      const Volume v = read_volume(files[k]);
      if (k == 0) g = v.grid;
      same = v.grid.dims == g.dims;
      const std::vector<float> f = v.to_float();
      planar.insert(planar.end(), f.begin(), f.end());
      const std::string t = tissue_of(files[k]);
      mats.push_back(default_material(t, int(k)));
      graded.push_back(!tissue_material(t) && t != "background");
    }
    if (same) grade_opacities_by_depth(g, planar.data(), int(files.size()), graded, &mats);
    for (size_t k = 0; k < files.size() && same; ++k)
      if (graded[k])
        cluster["materials"][tissue_of(files[k])] = {{"colour", mats[k].colour},
                                                     {"opacity", mats[k].opacity}};
  }
  // The modes `voxfuse render` starts in: PF-OPP on channels, composed on probabilities.
  cluster["fusion"] = {{"method", probs.empty() ? "PF-OPP" : "composed"}};
  return {{"camera", {{"azimuth", kFirstViewAzimuth}, {"elevation", kFirstViewElevation}}},
          {"clusters", json::array({cluster})}};
}

Viewer::Viewer(std::shared_ptr<Device> device, json scene, std::string name)
    : device_(std::move(device)), doc_(std::move(scene)), name_(std::move(name)) {
  parsed_ = parse_scene(doc_.dump(), name_, "/");
  if (parsed_.clusters.empty()) throw Error(name_ + ": the scene has no cluster");
  // An occupied-region camera is pinned to the region of the opening frame, so the view
  // stays put while the page changes materials or transfer functions, and the page's pan
  // and picking fit the same sphere; saved scenes carry it.
  if (parsed_.clusters[0].view.camera.fit == CameraFit::Occupied) {
    prepare(parsed_);
    if (const auto f = renderer_->occupied_sphere(0)) {
      const json fit = {{"centre", {(*f)[0], (*f)[1], (*f)[2]}}, {"radius", (*f)[3]}};
      doc_["camera"]["fit"] = fit;
      for (auto& c : doc_["clusters"])
        if (c.is_object() && c.contains("camera") && c["camera"].is_object())
          c["camera"]["fit"] = fit;
      parsed_ = parse_scene(doc_.dump(), name_, "/");
    }
  }
}

json Viewer::info() const {
  const SceneCluster& c = parsed_.clusters[0];
  json j;
  j["name"] = name_;
  j["size"] = {parsed_.width, parsed_.height};
  for (const auto& o : c.objects) j["objects"].push_back(o.name);
  for (size_t k = 0; k < c.prob_files.size(); ++k)
    j["materials"].push_back({{"name", tissue_of(c.prob_files[k])},
                              {"colour", c.materials[k].colour},
                              {"opacity", c.materials[k].opacity}});
  std::vector<std::string> modes;
  for (int id = 0; id < VF_FUSION_COUNT; ++id) {  // the fusion table's rows, in order
    const bool material = is_material_mode(Fusion(id));
    if ((material && !c.prob_files.empty()) || (!material && !c.objects.empty()))
      modes.push_back(fusion_name(Fusion(id)));
  }
  j["modes"] = modes;
  j["mode"] = fusion_name(c.fusion);
  j["decisions"] = {"max", "proportional", "fixed", "expression"};
  j["shading_models"] = {"phong", "emission-absorption", "emission", "hybrid"};
  j["gradients"] = {"sobel", "central", "forward", "backward"};
  // The sphere the camera fits (the pinned one, else the first volume's grid's bounding
  // sphere), as the renderer fits it.
  const std::string first = c.objects.empty() ? c.prob_files[0] : c.objects[0].file;
  const Grid g = read_volume(first).grid;
  const std::array<double, 4> f = c.view.camera.fit == CameraFit::Sphere
                                      ? c.view.camera.fit_sphere
                                      : render_detail::grid_sphere(g);
  const std::array<double, 3> centre = {f[0], f[1], f[2]};
  const double r = f[3];
  j["centre"] = centre;
  j["radius"] = r;
  j["camera"] = {{"azimuth", c.view.camera.azimuth_deg},
                 {"elevation", c.view.camera.elevation_deg},
                 {"zoom", c.view.camera.zoom},
                 {"fov", c.view.camera.fov_deg}};
  return j;
}

json Viewer::apply(const json& view, Scene* parsed) const {
  require_object(view, "the view");
  json doc = doc_;
  json& cluster = doc["clusters"][0];
  for (auto it = view.begin(); it != view.end(); ++it) {
    const std::string& k = it.key();
    const json& v = it.value();
    if (k == "camera" || k == "shading") {
      require_object(v, k);
      if (k == "camera") {
        doc["camera"] = v;  // the page's camera replaces the scene's and the clusters'
        const json& fit =
            doc_["clusters"][0].contains("camera") && doc_["clusters"][0]["camera"].contains("fit")
                ? doc_["clusters"][0]["camera"]["fit"]
            : doc_.contains("camera") ? doc_["camera"].value("fit", json())
                                      : json();
        if (!v.contains("fit") && !fit.is_null()) doc["camera"]["fit"] = fit;
        for (auto& c : doc["clusters"]) c.erase("camera");
      } else {
        merge(doc["shading"], v);
      }
    } else if (k == "lights") {
      if (!v.is_array()) refuse(k, "expected a list of lights");
      doc["lights"] = v;
    } else if (k == "preferences") {
      require_object(v, k);
      for (auto p = v.begin(); p != v.end(); ++p)
        if (p.key() != "step" && p.key() != "early_termination" && p.key() != "gradient" &&
            p.key() != "background")
          refuse("preferences." + p.key(), "not settable from the page");
      merge(doc["preferences"], v);
    } else if (k == "fusion") {
      require_object(v, k);
      no_files(v);
      cluster["fusion"] = v;
    } else if (k == "materials") {
      require_object(v, k);
      for (auto m = v.begin(); m != v.end(); ++m) {
        require_object(m.value(), "materials." + m.key());
        for (auto f = m.value().begin(); f != m.value().end(); ++f)
          if (f.key() != "colour" && f.key() != "opacity" && f.key() != "surface")
            refuse("materials." + m.key() + "." + f.key(), "not settable from the page");
      }
      merge(cluster["materials"], v);
    } else if (k == "objects") {
      // One entry per object of the first cluster (null: unchanged): an inline transfer
      // function and / or a constant opacity.
      const size_t n = cluster.contains("objects") ? cluster["objects"].size() : 0;
      if (!v.is_array() || v.size() > n)
        refuse(k, "expected a list of at most " + std::to_string(n) + " entries (one per object)");
      for (size_t i = 0; i < v.size(); ++i) {
        if (v[i].is_null()) continue;
        const std::string at = "objects[" + std::to_string(i) + "]";
        require_object(v[i], at);
        for (auto f = v[i].begin(); f != v[i].end(); ++f)
          if (f.key() != "tf" && f.key() != "constant_opacity")
            refuse(at + "." + f.key(), "not settable from the page");
        if (v[i].contains("tf") && !v[i]["tf"].is_object())
          refuse(at + ".tf",
                 "expected an inline transfer function (file names are not accepted "
                 "from the page)");
        for (auto f = v[i].begin(); f != v[i].end(); ++f)
          cluster["objects"][i][f.key()] = f.value();
      }
    } else if (k == "size") {
      if (!v.is_array() || v.size() != 2 || !v[0].is_number_integer() ||
          !v[1].is_number_integer() || v[0].get<int64_t>() < 1 || v[1].get<int64_t>() < 1 ||
          v[0].get<int64_t>() > kMaxSide || v[1].get<int64_t>() > kMaxSide)
        refuse(k, "expected [width, height], each 1 to " + std::to_string(kMaxSide));
      doc["output"]["size"] = v;
    } else {
      refuse(k,
             "unknown key (expected camera, lights, shading, preferences, fusion, materials, "
             "objects, size)");
    }
  }
  Scene scene = parse_scene(doc.dump(), "view", "/");  // its errors are the scene format's
  if (parsed) *parsed = std::move(scene);
  return doc;
}

void Viewer::prepare(const Scene& scene) {
  if (!renderer_ || !renderer_->update(scene)) {
    renderer_.reset();  // its device buffers go before the new ones are made
    renderer_ = std::make_unique<SceneRenderer>(device_, scene);
  }
}

Frame Viewer::frame(const Scene& scene, int downscale, FrameFormat format) {
  std::lock_guard<std::mutex> lock(render_);
  Frame f;
  const auto t0 = std::chrono::steady_clock::now();
  prepare(scene);
  SceneRenderOptions o;
  o.downscale = std::clamp(downscale, 1, 8);
  const Image img = renderer_->render(o);
  f.render_ms = since_ms(t0);
  f.samples = renderer_->last_stats().samples;
  f.packet = renderer_->last_stats().packet;
  const auto t1 = std::chrono::steady_clock::now();
  const bool jpeg = format == FrameFormat::Jpeg;
  f.bytes = jpeg ? encode_jpeg(img, 85) : encode_png(img, 1);
  f.mime = jpeg ? "image/jpeg" : "image/png";
  f.encode_ms = since_ms(t1);
  f.width = img.width;
  f.height = img.height;
  return f;
}

Slicer& Viewer::slicer() {
  if (!slicer_) slicer_ = std::make_unique<Slicer>(parsed_.clusters[0], *device_);
  return *slicer_;
}

Grid Viewer::slicer_grid() {
  std::lock_guard<std::mutex> lock(slices_);
  return slicer().grid();
}

json Viewer::histogram(int object, int bins) {
  const SceneCluster& c = parsed_.clusters[0];
  if (object < 0 || object >= static_cast<int>(c.objects.size()))
    throw Error("histogram: object " + std::to_string(object) + " (the cluster has " +
                std::to_string(c.objects.size()) + ")");
  std::lock_guard<std::mutex> lock(slices_);
  const std::vector<float>& v = slicer().channel(object);
  float lo = HUGE_VALF, hi = -HUGE_VALF;
  for (float x : v)
    if (std::isfinite(x)) lo = std::min(lo, x), hi = std::max(hi, x);
  if (!(hi >= lo)) lo = 0, hi = 1;
  if (hi == lo) hi = lo + 1;
  std::vector<int64_t> counts(bins, 0);
  const double scale = bins / (double(hi) - lo);
  for (float x : v)
    if (std::isfinite(x))
      ++counts[std::min<int64_t>(bins - 1, static_cast<int64_t>((x - lo) * scale))];
  const SceneObject& o = c.objects[object];
  const TransferFunction tf = o.tf ? *o.tf : default_transfer_function(read_volume(o.file), object);
  json points = json::array();
  for (const auto& p : tf.points)
    points.push_back({p.value, p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]});
  return {{"object", object}, {"name", o.name},   {"min", lo},
          {"max", hi},        {"counts", counts}, {"points", points}};
}

json Viewer::slices_info() {
  std::lock_guard<std::mutex> lock(slices_);
  return slicer().info();
}

std::vector<unsigned char> Viewer::slice_png(int plane, int64_t index, int channel,
                                             const SliceOverlay& overlay) {
  std::lock_guard<std::mutex> lock(slices_);
  return encode_png(slicer().slice(plane, index, channel, overlay), 1);
}

namespace {

using V3 = std::array<double, 3>;
V3 load3(const float* v) {
  return {v[0], v[1], v[2]};
}
double dot3(const V3& a, const V3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// Pixel (x, y) (centre coordinates, row 0 on top) of world point w under the camera of p,
// the inverse of vf_camera_ray; nothing behind a perspective camera.
std::optional<std::array<double, 2>> project(const RaycastParams& p, const V3& w) {
  const V3 eye = load3(p.eye), f = load3(p.forward), r = load3(p.right), u = load3(p.up);
  const V3 d = {w[0] - eye[0], w[1] - eye[1], w[2] - eye[2]};
  const double s = p.ortho ? 1.0 : dot3(d, f);
  if (!(s > 0)) return std::nullopt;
  const double uu = dot3(d, r) / (s * dot3(r, r)), vv = dot3(d, u) / (s * dot3(u, u));
  return std::array<double, 2>{(uu + 1) / 2 * p.width - 0.5, (1 - vv) / 2 * p.height - 0.5};
}

}  // namespace

json Viewer::pick(const Scene& scene, int x, int y) {
  RaycastParams cam;
  float depth = 0;
  {
    std::lock_guard<std::mutex> lock(render_);
    prepare(scene);
    const Image img = renderer_->render({});
    if (x < 0 || y < 0 || x >= img.width || y >= img.height)
      throw Error("pick: pixel (" + std::to_string(x) + ", " + std::to_string(y) +
                  ") outside the " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                  " frame");
    depth = img.depth.empty() ? HUGE_VALF : img.depth[size_t(y) * img.width + x];
    cam = render_detail::camera_params(slicer_grid(), renderer_->settings(0, {}));
  }
  json j = {{"hit", false}};
  if (!std::isfinite(depth)) return j;
  VfVec3 o, d;
  vf_camera_ray(&cam, x, y, &o, &d);
  const V3 w = {o.x + depth * d.x, o.y + depth * d.y, o.z + depth * d.z};
  std::lock_guard<std::mutex> lock(slices_);
  const auto v = slicer().voxel_of(w);
  if (!v) return j;
  j = slicer().probe(*v);
  j["hit"] = true;
  j["depth_mm"] = depth;
  j["point"] = w;
  return j;
}

json Viewer::probe(const Scene& scene, const std::array<int64_t, 3>& voxel) {
  json j;
  {
    std::lock_guard<std::mutex> lock(slices_);
    j = slicer().probe(voxel);
  }
  RenderSettings st;
  {
    std::lock_guard<std::mutex> lock(render_);
    prepare(scene);
    st = renderer_->settings(0, {});
  }
  const RaycastParams cam = render_detail::camera_params(slicer_grid(), st);
  const auto px = project(cam, j["world"].get<V3>());
  j["pixel"] = px ? json(*px) : json(nullptr);
  return j;
}

}  // namespace voxfuse::serve
