// voxfuse._voxfuse.Renderer and SceneFile: ray casting of volumes uploaded once (channels
// with transfer functions, or probabilities with materials) or of a scene file, into RGBA and
// depth arrays that are views of the library's image.
#include "voxfuse/render.hpp"

#include "bindings.hpp"
#include "core/limits.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/grids.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::py_bind {
namespace {

struct PyImage {
  Image image;
};

struct PyRenderer {
  std::shared_ptr<PyDevice> device;
  std::unique_ptr<VolumeRenderer> renderer;
  bool probabilities = false;  ///< the volumes are probabilities (material modes)
  std::vector<std::string> names;
  std::vector<TransferFunction> default_tfs;  ///< channels: one per volume
  RenderStats stats;
};

struct PyScene {
  std::shared_ptr<PyDevice> device;
  Scene scene;
  std::unique_ptr<SceneRenderer> renderer;
  RenderStats stats;
};

float real(const py::dict& d, const char* key, const limits::Range& r) {
  const double v = d[key].cast<double>();
  limits::require(key, v, r);
  return static_cast<float>(v);
}

// A transfer function: JSON text, a file name, or a list of [value, r, g, b, a] points.
TransferFunction tf_of(const py::handle& h, const std::string& where) {
  if (py::isinstance<py::str>(h)) {
    const std::string s = h.cast<std::string>();
    const size_t first = s.find_first_not_of(" \t\r\n");
    if (first != std::string::npos && (s[first] == '{' || s[first] == '['))
      return parse_transfer_function(s, where);
    return read_transfer_function(s);
  }
  TransferFunction tf;
  for (const auto& p : h.cast<std::vector<std::vector<double>>>()) {
    if (p.size() != 5) throw Error(where + ": each point is [value, r, g, b, a]");
    tf.points.push_back({float(p[0]), {float(p[1]), float(p[2]), float(p[3]), float(p[4])}});
  }
  if (tf.points.empty()) throw Error(where + ": no points");
  for (size_t i = 1; i < tf.points.size(); ++i)
    if (!(tf.points[i].value >= tf.points[i - 1].value))
      throw Error(where + ": the points' values are not sorted");
  return tf;
}

void set_decision(const std::string& spec, RenderSettings& st, int n) {
  const auto prefixed = [&](const char* p) { return spec.rfind(p, 0) == 0; };
  if (!prefixed("expr:") && !prefixed("ranges:")) {
    st.decision = parse_decision(spec);
    if (st.decision == Decision::Expression || st.decision == Decision::Ranges)
      throw Error("decision: " + spec + " needs its text: expr:EXPRESSION or ranges:TABLE");
    return;
  }
  const unsigned reads = decision_inputs(st.fusion);
  if (reads == 0)
    throw Error(std::string("decision: mode ") + fusion_name(st.fusion) +
                " takes no decision function");
  if (prefixed("expr:")) {
    try {
      st.expression = parse_decision_expression(spec.substr(5), n, is_mpp(st.fusion), reads);
    } catch (const DecisionError& e) {
      throw Error("decision: expr: " + e.detail());
    }
    st.decision = Decision::Expression;
    return;
  }
  st.ranges = parse_range_table(spec.substr(7), n, is_mpp(st.fusion), reads, "decision: ranges:");
  st.decision = Decision::Ranges;
}

// The keyword settings voxfuse.Scene.render passes on (every key present).
RenderSettings settings_of(const PyRenderer& r, const py::dict& d) {
  RenderSettings st;
  const int n = static_cast<int>(r.names.size());
  const auto size = d["size"].cast<std::pair<double, double>>();
  limits::require("size", size.first, limits::kImageSide);
  limits::require("size", size.second, limits::kImageSide);
  st.width = static_cast<int>(size.first);
  st.height = static_cast<int>(size.second);
  const std::string mode = d["mode"].is_none() ? (r.probabilities ? "composed" : "PF-OPP")
                                               : d["mode"].cast<std::string>();
  st.fusion = parse_fusion(mode);
  if (is_material_mode(st.fusion) != r.probabilities)
    throw Error(std::string("mode ") + fusion_name(st.fusion) + " needs " +
                (r.probabilities ? "channel volumes" : "probabilities") + "; this scene holds " +
                (r.probabilities ? "probabilities" : "channels"));
  set_decision(d["decision"].cast<std::string>(), st, r.probabilities ? 0 : n);
  st.camera.azimuth_deg = real(d, "azimuth", limits::kAzimuth);
  st.camera.elevation_deg = real(d, "elevation", limits::kElevation);
  st.camera.fov_deg = real(d, "fov", limits::kFov);
  st.camera.zoom = real(d, "zoom", limits::kZoom);
  const double distance = d["distance"].cast<double>();  // 0: fit the volume into the view
  if (distance != 0) st.camera.distance_mm = real(d, "distance", limits::kDistance);
  const std::string fit = d["fit"].cast<std::string>();
  if (fit != "occupied" && fit != "grid")
    throw Error("fit: \"" + fit + "\" (expected occupied or grid)");
  st.camera.fit = fit == "grid" ? CameraFit::Grid : CameraFit::Occupied;
  st.camera.orthographic = d["ortho"].cast<bool>();
  st.step_vox = real(d, "step", limits::kStep);
  st.iso = real(d, "iso", limits::kRenderIso);
  st.shading = d["shading"].cast<bool>();
  st.model = parse_shading_model(d["shading_model"].cast<std::string>());
  st.gradient = parse_gradient_method(d["gradient"].cast<std::string>());
  st.gradient_on_the_fly = d["gradient_on_the_fly"].cast<bool>();
  st.gradient_of_norm = d["gradient_norm"].cast<bool>();
  st.sampling = parse_sampling(d["sampling"].cast<std::string>());
  st.grey_value = d["grey"].cast<bool>();
  st.depth_cue = real(d, "depth_cue", limits::kDepthCue);
  if (!d["early_termination"].cast<bool>()) st.term_alpha = 2;
  const auto bg = d["background"].cast<std::vector<double>>();
  if (bg.size() != 4) throw Error("background: 4 values (r, g, b, a)");
  for (int c = 0; c < 4; ++c) {
    limits::require("background", bg[c], limits::kUnit);
    st.background[c] = static_cast<float>(bg[c]);
  }
  for (const double w : d["weights"].cast<std::vector<double>>()) {
    limits::require("weights", w, limits::kWeight);
    st.weights.push_back(static_cast<float>(w));
  }
  st.fixed_index = static_cast<int>(real(d, "index", limits::kIndex));
  if (r.probabilities) {
    const py::object mats = d["materials"];
    for (int k = 0; k < n; ++k) st.materials.push_back(default_material(r.names[k], k));
    if (!mats.is_none()) {
      const auto given = mats.cast<std::vector<std::vector<double>>>();
      if (static_cast<int>(given.size()) != n)
        throw Error("materials: " + std::to_string(given.size()) + " for " + std::to_string(n) +
                    " probability volumes");
      for (int k = 0; k < n; ++k) {
        if (given[k].size() != 4) throw Error("materials: each is (r, g, b, alpha)");
        for (int c = 0; c < 4; ++c)
          limits::require("materials[" + std::to_string(k) + "]", given[k][c], limits::kUnit);
        st.materials[k].colour = {float(given[k][0]), float(given[k][1]), float(given[k][2])};
        st.materials[k].opacity = float(given[k][3]);
      }
    }
  } else {
    const py::object tfs = d["tfs"];
    if (tfs.is_none()) {
      st.tfs = r.default_tfs;
    } else {
      const py::list l = tfs.cast<py::list>();
      if (static_cast<int>(l.size()) != n)
        throw Error("tfs: " + std::to_string(l.size()) + " transfer functions for " +
                    std::to_string(n) + " channels");
      for (int k = 0; k < n; ++k) st.tfs.push_back(tf_of(l[k], "tfs[" + std::to_string(k) + "]"));
    }
    st.study_tf = st.tfs[0];
  }
  return st;
}

py::object image_array(py::object self, bool depth) {
  const Image& im = self.cast<PyImage&>().image;
  const py::ssize_t s = sizeof(float), w = im.width, h = im.height;
  if (depth) {
    if (im.depth.empty()) return py::none();
    return view(py::dtype::of<float>(), {h, w}, {s * w, s}, im.depth.data(), self);
  }
  return view(py::dtype::of<float>(), {h, w, 4}, {s * w * 4, s * 4, s}, im.rgba.data(), self);
}

std::shared_ptr<PyRenderer> make_renderer(const std::vector<std::shared_ptr<PyVolume>>& volumes,
                                          const std::vector<std::string>& names, bool probabilities,
                                          const py::object& device) {
  auto r = std::make_shared<PyRenderer>();
  r->device = device_of(device);
  r->probabilities = probabilities;
  r->names = names;
  Released(r->device).run([&](const Tick&) {
    std::vector<Volume> vols;
    for (const auto& v : volumes) vols.push_back(std::move(v->volume));
    // Channels may lie on their own grids in one world frame (as `voxfuse render` takes them):
    // sampled there, rays on the reference grid (the finest). Probabilities share one grid.
    Study study = probabilities ? make_study(std::move(vols), names)
                                : make_study_on_grids(std::move(vols), names, std::nullopt, {});
    if (study.channel_count() > 8)
      throw Error("render: " + std::to_string(study.channel_count()) +
                  " volumes (at most 8 are rendered together)");
    const Grid reference =
        ray_grid(*r->device->device, study, probabilities, Interpolation::Trilinear, "").reference;
    for (size_t k = 0; k < study.channel_count() && !probabilities; ++k)
      r->default_tfs.push_back(default_transfer_function(study.channels[k], int(k), &reference));
    r->renderer = std::make_unique<VolumeRenderer>(r->device->device, reference, study.channels);
  });
  return r;
}

}  // namespace

void bind_render(py::module_& m) {
  py::class_<PyImage, std::shared_ptr<PyImage>>(m, "Image")
      .def_property_readonly("rgba", [](py::object self) { return image_array(self, false); })
      .def_property_readonly("depth", [](py::object self) { return image_array(self, true); })
      .def("write", [](const PyImage& p, const std::string& path) {
        py::gil_scoped_release nogil;
        write_image(path, p.image);
      });
  auto stats = [](const RenderStats& s) {
    py::dict out;
    out["ms"] = s.ms;
    out["samples"] = s.samples;
    out["images"] = s.images;
    out["packet"] = s.packet;
    return out;
  };
  py::class_<PyRenderer, std::shared_ptr<PyRenderer>>(m, "Renderer")
      .def(py::init(&make_renderer), py::arg("volumes"), py::arg("names"), py::arg("probabilities"),
           py::arg("device"))
      .def("render",
           [](PyRenderer& r, const py::dict& settings) {
             const RenderSettings st = settings_of(r, settings);
             auto out = std::make_shared<PyImage>();
             Released(r.device).run([&](const Tick&) {
               out->image = r.renderer->render(st);
               r.stats = r.renderer->last_stats();
             });
             return out;
           })
      .def_property_readonly("stats", [stats](const PyRenderer& r) { return stats(r.stats); });
  py::class_<PyScene, std::shared_ptr<PyScene>>(m, "SceneFile")
      .def(py::init([](const std::string& text, const std::string& where,
                       const std::string& base_dir, const py::object& device) {
             auto s = std::make_shared<PyScene>();
             s->scene = parse_scene(text, where, base_dir);  // checked before the device opens
             s->device = device_of(device);
             Released(s->device).run([&](const Tick&) {
               s->renderer = std::make_unique<SceneRenderer>(s->device->device, s->scene);
             });
             return s;
           }),
           py::arg("text"), py::arg("where"), py::arg("base_dir"), py::arg("device"))
      .def(
          "render",
          [](PyScene& s, int frame, int frames, int downscale) {
            limits::require("frames", frames, limits::kTurntable);
            if (frame < 0 || frame >= frames)
              throw Error("frame: " + std::to_string(frame) + " is not in [0, " +
                          std::to_string(frames - 1) + "]");
            if (downscale != 1 && downscale != 2 && downscale != 4)
              throw Error("downscale: 1, 2 (half resolution) or 4 (quarter)");
            SceneRenderOptions ro;
            ro.frame = frame;
            ro.frames = frames;
            ro.downscale = downscale;
            auto out = std::make_shared<PyImage>();
            Released(s.device).run([&](const Tick&) {
              out->image = s.renderer->render(ro);
              s.stats = s.renderer->last_stats();
            });
            return out;
          },
          py::arg("frame") = 0, py::arg("frames") = 1, py::arg("downscale") = 1)
      .def_property_readonly("output", [](const PyScene& s) { return s.scene.output; })
      .def_property_readonly("stats", [stats](const PyScene& s) { return stats(s.stats); });
}

}  // namespace voxfuse::py_bind
