// voxfuse._voxfuse.classify: the options from a Python dict (checked against the same ranges
// as the command's), the study from volumes, and the classification as a Python object whose
// arrays are views of the library's buffers.
#include "voxfuse/classify.hpp"

#include "bindings.hpp"
#include "core/limits.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::py_bind {
namespace {

struct PyClassification {
  std::shared_ptr<PyDevice> device;
  Classification c;
};

double number(const py::dict& d, const char* key, const limits::Range& r) {
  const double v = d[key].cast<double>();
  limits::require(key, v, r);
  return v;
}

std::string text(const py::dict& d, const char* key) {
  return d[key].cast<std::string>();
}

// The keyword options voxfuse.classify passes on (every key present, Python's defaults).
ClassifyOptions options_of(const py::dict& d, int channels) {
  ClassifyOptions o;
  const py::object classes = d["classes"];
  if (py::isinstance<py::str>(classes)) {
    if (classes.cast<std::string>() != "auto")
      throw Error("classes: \"" + classes.cast<std::string>() + "\" is neither a number nor auto");
    o.classes = 0;
  } else {
    o.classes = static_cast<int>(number(d, "classes", limits::kClasses));
  }
  const auto range = d["auto_range"].cast<std::pair<double, double>>();
  limits::require("auto_range", range.first, limits::kClasses);
  limits::require("auto_range", range.second, limits::kClasses);
  o.auto_min = static_cast<int>(range.first);
  o.auto_max = static_cast<int>(range.second);
  if (o.auto_min > o.auto_max)
    throw Error("auto_range: " + std::to_string(o.auto_min) + " is above " +
                std::to_string(o.auto_max));
  const std::string cov = text(d, "covariance");
  if (cov != "full" && cov != "diag" && cov != "tied" && cov != "auto")
    throw Error("covariance: \"" + cov + "\" (full, diag, tied or auto)");
  o.covariance_auto = cov == "auto";
  o.covariance = cov == "full"   ? Covariance::Full
                 : cov == "tied" ? Covariance::Tied
                                 : Covariance::Diagonal;
  o.neighbourhood.weighting = parse_weighting(text(d, "weighting"));
  o.neighbourhood.strength = number(d, "strength", limits::kStrength);
  o.neighbourhood.connectivity = d["connectivity"].cast<int>();
  if (o.neighbourhood.connectivity != 6 && o.neighbourhood.connectivity != 18 &&
      o.neighbourhood.connectivity != 26)
    throw Error("connectivity: " + std::to_string(o.neighbourhood.connectivity) + " (6, 18 or 26)");
  o.neighbourhood.include_self = d["include_self"].cast<bool>();
  o.neighbourhood.distance_weighted = d["distance_weighted"].cast<bool>();
  o.max_iterations = static_cast<int>(number(d, "max_iterations", limits::kMaxIterations));
  o.tolerance = number(d, "tolerance", limits::kTolerance);
  o.seed = d["seed"].cast<uint64_t>();
  o.init_subsample = static_cast<int64_t>(number(d, "init_subsample", limits::kInitSubsample));
  o.init_restarts = static_cast<int>(number(d, "init_restarts", limits::kInitRestarts));
  const std::string init = text(d, "init");
  if (init != "best" && init != "channel" && init != "kmeans")
    throw Error("init: \"" + init + "\" (best, channel or kmeans)");
  o.init = init == "best" ? Init::Best : init == "channel" ? Init::Channel : Init::KMeans;
  if (!d["init_channel"].is_none()) {
    const int c = d["init_channel"].cast<int>();
    if (c < 0 || c >= channels)
      throw Error("init_channel: " + std::to_string(c) + " is not a channel index (0 to " +
                  std::to_string(channels - 1) + ")");
    o.init_channel = c;
  }
  if (!d["init_means"].is_none())
    o.init_means = d["init_means"].cast<std::vector<std::vector<double>>>();
  o.bias = parse_bias_mode(text(d, "bias"), "bias");
  o.bias_order = static_cast<int>(number(d, "bias_order", limits::kBiasOrder));
  const std::string field = text(d, "bias_field");
  if (field != "shared" && field != "per-channel")
    throw Error("bias_field: \"" + field + "\" (shared or per-channel)");
  o.bias_shared = field == "shared";
  o.outliers.mode = parse_outlier_mode(text(d, "outliers"), "outliers");
  if (!d["lesion_channel"].is_none()) {
    const int c = d["lesion_channel"].cast<int>();
    if (c < 0 || c >= channels)
      throw Error("lesion_channel: " + std::to_string(c) + " is not a channel index (0 to " +
                  std::to_string(channels - 1) + ")");
    o.outliers.channel = c;
  }
  o.partial_volume = parse_partial_volume_mode(text(d, "partial_volume"), "partial_volume");
  o.ensemble = parse_ensemble_mode(text(d, "ensemble"), "ensemble");
  o.corrected_channels = d["corrected_channels"].cast<bool>();
  o.storage = parse_probability_type(text(d, "prob_type"));
  return o;
}

std::shared_ptr<PyClassification> run(const std::vector<std::shared_ptr<PyVolume>>& channels,
                                      const std::vector<std::string>& names,
                                      const std::shared_ptr<PyVolume>& mask, const py::dict& opts,
                                      const py::object& device, const py::object& progress) {
  ClassifyOptions o = options_of(opts, static_cast<int>(channels.size()));
  auto out = std::make_shared<PyClassification>();
  out->device = device_of(device);
  Released(out->device)
      .run(
          [&](const Tick& tick) {
            // The volumes are the ones voxfuse.classify made for this call: taken, not copied.
            std::vector<Volume> vols;
            for (const auto& c : channels) vols.push_back(std::move(c->volume));
            std::optional<Volume> m;
            if (mask) m = std::move(mask->volume);
            const Study study = make_study(std::move(vols), names, std::move(m));
            o.on_iteration = [&](int it, double ll) { tick(it, ll); };
            out->c = classify(*out->device->device, study, o);
            out->c.options.on_iteration = nullptr;  // it refers to this frame
          },
          progress);
  return out;
}

py::dict model_of(const Classification& c) {
  const py::ssize_t K = c.classes, n = c.channels;
  py::array_t<double> means({K, n}), covs({K, n, n}), weights(K);
  auto mm = means.mutable_unchecked<2>();
  auto cc = covs.mutable_unchecked<3>();
  auto ww = weights.mutable_unchecked<1>();
  for (py::ssize_t k = 0; k < K; ++k) {
    const GaussianClass& g = c.model[k];
    for (py::ssize_t i = 0; i < n; ++i) {
      mm(k, i) = g.mean[i];
      for (py::ssize_t j = 0; j < n; ++j) cc(k, i, j) = g.covariance[i * n + j];
    }
    ww(k) = g.weight;
  }
  py::dict out;
  out["means"] = means;
  out["covariances"] = covs;
  out["weights"] = weights;
  out["covariance"] = covariance_name(c.options.covariance);
  return out;
}

}  // namespace

void bind_classify(py::module_& m) {
  py::class_<PyClassification, std::shared_ptr<PyClassification>>(m, "Classification")
      .def_property_readonly("probabilities",
                             [](py::object self) {
                               const Classification& c = self.cast<PyClassification&>().c;
                               const auto& d = c.grid.dims;
                               const py::ssize_t s = sizeof(float);
                               return view(py::dtype::of<float>(), {d[0], d[1], d[2], c.classes},
                                           {s, s * d[0], s * d[0] * d[1], s * c.grid.voxels()},
                                           c.probabilities.data(), self);
                             })
      .def_property_readonly("quantised",
                             [](py::object self) -> py::object {
                               const Classification& c = self.cast<PyClassification&>().c;
                               if (c.quantised.empty()) return py::none();
                               const auto& d = c.grid.dims;
                               const py::ssize_t s = sizeof(uint16_t);
                               return view(py::dtype::of<uint16_t>(), {d[0], d[1], d[2], c.classes},
                                           {s, s * d[0], s * d[0] * d[1], s * c.grid.voxels()},
                                           c.quantised.data(), self);
                             })
      .def_property_readonly("labels",
                             [](py::object self) {
                               return volume_view(self.cast<PyClassification&>().c.labels, self);
                             })
      .def_property_readonly("corrected",
                             [](py::object self) {
                               py::list out;
                               for (const Volume& v : self.cast<PyClassification&>().c.corrected)
                                 out.append(volume_view(v, self));
                               return out;
                             })
      .def_property_readonly("model", [](const PyClassification& p) { return model_of(p.c); })
      .def_property_readonly("report",
                             [](const PyClassification& p) { return classification_report(p.c); })
      .def_property_readonly("classes", [](const PyClassification& p) { return p.c.classes; })
      .def_property_readonly("iterations", [](const PyClassification& p) { return p.c.iterations; })
      .def_property_readonly("converged", [](const PyClassification& p) { return p.c.converged; })
      .def_property_readonly("log_likelihood",
                             [](const PyClassification& p) { return p.c.log_likelihood; })
      .def_property_readonly("masked_voxels",
                             [](const PyClassification& p) { return p.c.masked_voxels; })
      .def_property_readonly("warnings", [](const PyClassification& p) { return p.c.warnings; })
      .def_property_readonly("seconds", [](const PyClassification& p) { return p.c.seconds; })
      .def_property_readonly("device", [](const PyClassification& p) { return p.c.device; })
      .def("write",
           [](PyClassification& p, const std::string& dir, const std::vector<std::string>& names) {
             std::vector<std::string> files;
             Released(p.device).run([&](const Tick&) {
               files = write_classification(*p.device->device, p.c, dir, names);
             });
             return files;
           });
  m.def("classify", &run, py::arg("channels"), py::arg("names"), py::arg("mask"),
        py::arg("options"), py::arg("device"), py::arg("progress"));
}

}  // namespace voxfuse::py_bind
