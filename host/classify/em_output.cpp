// What classify() produces on disk: probability maps, labels, a picture and a JSON report;
// plus names of the options and the Dice coefficient.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "voxfuse/classify.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/slices.hpp"

namespace voxfuse {

const char* init_name(Init i) {
  switch (i) {
    case Init::Channel:
      return "channel";
    case Init::KMeans:
      return "kmeans";
    case Init::Best:
      break;
  }
  return "best";
}

const char* bias_name(BiasMode b) {
  switch (b) {
    case BiasMode::On:
      return "on";
    case BiasMode::Auto:
      return "auto";
    case BiasMode::Off:
      break;
  }
  return "off";
}

const char* partial_volume_name(PartialVolumeMode m) {
  switch (m) {
    case PartialVolumeMode::On:
      return "on";
    case PartialVolumeMode::Auto:
      return "auto";
    case PartialVolumeMode::Off:
      break;
  }
  return "off";
}

const char* ensemble_name(EnsembleMode m) {
  switch (m) {
    case EnsembleMode::Marginal:
      return "marginal";
    case EnsembleMode::Refit:
      return "refit";
    case EnsembleMode::Off:
      break;
  }
  return "off";
}

const char* outlier_name(OutlierMode m) {
  switch (m) {
    case OutlierMode::On:
      return "on";
    case OutlierMode::Auto:
      return "auto";
    case OutlierMode::Off:
      break;
  }
  return "off";
}

namespace {
// The mode named "off", "on" or "auto".
template <typename Mode>
Mode parse_mode(const std::string& s, const std::string& what) {
  if (s == "off") return Mode::Off;
  if (s == "on") return Mode::On;
  if (s == "auto") return Mode::Auto;
  throw Error(what + ": \"" + s + "\" (off, on or auto)");
}
}  // namespace

BiasMode parse_bias_mode(const std::string& s, const std::string& what) {
  return parse_mode<BiasMode>(s, what);
}
OutlierMode parse_outlier_mode(const std::string& s, const std::string& what) {
  return parse_mode<OutlierMode>(s, what);
}
PartialVolumeMode parse_partial_volume_mode(const std::string& s, const std::string& what) {
  return parse_mode<PartialVolumeMode>(s, what);
}
EnsembleMode parse_ensemble_mode(const std::string& s, const std::string& what) {
  if (s == "off") return EnsembleMode::Off;
  if (s == "marginal") return EnsembleMode::Marginal;
  if (s == "refit") return EnsembleMode::Refit;
  throw Error(what + ": \"" + s + "\" (off, marginal or refit)");
}

const char* covariance_name(Covariance c) {
  switch (c) {
    case Covariance::Full:
      return "full";
    case Covariance::Tied:
      return "tied";
    case Covariance::Diagonal:
      break;
  }
  return "diagonal";
}

const char* weighting_name(Weighting w) {
  switch (w) {
    case Weighting::None:
      return "none";
    case Weighting::Paper:
      return "paper";
    case Weighting::Prior:
      return "prior";
    default:
      return "potts";
  }
}

Weighting parse_weighting(const std::string& s) {
  for (Weighting w : {Weighting::None, Weighting::Paper, Weighting::Prior, Weighting::Potts})
    if (s == weighting_name(w)) return w;
  throw Error("unknown weighting \"" + s + "\" (none, paper, prior, potts)");
}

ProbabilityType parse_probability_type(const std::string& s) {
  if (s == "f32") return ProbabilityType::F32;
  if (s == "u16") return ProbabilityType::U16;
  if (s == "u8") return ProbabilityType::U8;
  throw Error("unknown probability type \"" + s + "\" (f32, u16, u8)");
}

double dice(const Volume& a, const Volume& b, int label) {
  if (a.voxels() != b.voxels()) throw Error("dice: volumes of different sizes");
  int64_t both = 0, na = 0, nb = 0;
  for (int64_t i = 0; i < a.voxels(); ++i) {
    const bool x = std::lround(a.value(i)) == label, y = std::lround(b.value(i)) == label;
    both += x && y;
    na += x;
    nb += y;
  }
  return na + nb ? 2.0 * both / double(na + nb) : 1.0;
}

namespace {

// Class colours: the first paper's four (red, green, blue, white), then more distinct hues.
const std::array<float, 3> kPalette[16] = {
    {0.9f, 0.15f, 0.1f}, {0.1f, 0.8f, 0.2f}, {0.15f, 0.3f, 1.0f}, {1, 1, 1},
    {1, 0.85f, 0.1f},    {0.9f, 0.2f, 0.9f}, {0.1f, 0.9f, 0.9f},  {1, 0.55f, 0.1f},
    {0.6f, 0.4f, 0.2f},  {0.5f, 0.5f, 0.5f}, {0.6f, 1, 0.6f},     {0.6f, 0.6f, 1},
    {1, 0.6f, 0.6f},     {0.4f, 0, 0.6f},    {0, 0.4f, 0.4f},     {0.8f, 0.8f, 0.4f}};

std::string class_name(const std::vector<std::string>& names, int k) {
  return k < static_cast<int>(names.size()) ? names[k] : "class " + std::to_string(k + 1);
}

// The planes [first, first + count) along axis a of the K planar maps on grid g, with the
// grid they fill (only dims and spacing differ from g's use by the slice renderer).
std::vector<float> slab(const Grid& g, const std::vector<float>& maps, int K, int a, int64_t first,
                        int64_t count, Grid* sub) {
  *sub = g;
  sub->dims[a] = count;
  const int64_t G = g.voxels(), S = sub->voxels();
  std::vector<float> out(static_cast<size_t>(S) * K);
  for (int k = 0; k < K; ++k)
    for (int64_t z = 0; z < sub->dims[2]; ++z)
      for (int64_t y = 0; y < sub->dims[1]; ++y) {
        const int64_t from =
            g.index(a == 0 ? first : 0, y + (a == 1 ? first : 0), z + (a == 2 ? first : 0));
        std::copy_n(maps.begin() + k * G + from, sub->dims[0],
                    out.begin() + k * S + sub->index(0, y, z));
      }
  return out;
}

// Eq. 2 of the first paper on axial, coronal and sagittal mid-slices, with a legend: each
// slice rendered from a slab of the planes it samples (the slice and the next, whose weight
// is 0 at a whole index) rather than from the whole maps.
Image classes_picture(Device& device, const Classification& c,
                      const std::vector<std::string>& names) {
  SliceStyle s;
  std::vector<std::string> labels;
  std::vector<std::array<float, 3>> colours;
  for (int k = 0; k < c.classes; ++k) {
    s.colours.push_back(kPalette[k]);
    s.windows.push_back({0, 1});
    labels.push_back(class_name(names, k));
    colours.push_back(kPalette[k]);
  }
  // The renderers share the device; the no-op deleter leaves its lifetime to the caller.
  const std::shared_ptr<Device> shared(&device, [](Device*) {});
  std::vector<Image> tiles;
  for (Axis axis : {Axis::Axial, Axis::Coronal, Axis::Sagittal}) {
    SliceView view = mid_slice(c.grid, axis);
    const int a = static_cast<int>(axis);
    const int64_t first = static_cast<int64_t>(view.slice);
    Grid sub;
    const std::vector<float> planes = slab(c.grid, c.probabilities, c.classes, a, first,
                                           std::min<int64_t>(2, c.grid.dims[a] - first), &sub);
    view.slice -= static_cast<float>(first);
    tiles.push_back(SliceRenderer(shared, sub, planes, c.classes).render(s, view));
  }
  return add_legend(tile_images(tiles, 3), labels, colours);
}

}  // namespace

namespace {

// Removes what an earlier run left in dir that this one does not overwrite: its report.json
// first (so no manifest ever lists a mix of two runs), then every prob_<k>.nii[.gz] beyond
// this run's K classes or in the other compression, and corrected_<c> beyond its corrected
// channels. Warns with what went.
void remove_stale_outputs(const std::string& dir, int classes, int corrected) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::remove(fs::path(dir) / "report.json", ec);
  std::vector<std::string> gone;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    const bool gz = n.size() > 7 && n.compare(n.size() - 7, 7, ".nii.gz") == 0;
    const bool nii = n.size() > 4 && n.compare(n.size() - 4, 4, ".nii") == 0;
    const bool prob = n.rfind("prob_", 0) == 0, corr = n.rfind("corrected_", 0) == 0;
    if (!(prob || corr) || !(gz || nii)) continue;
    const size_t at = prob ? 5 : 10;
    const std::string k = n.substr(at, n.size() - at - (gz ? 7 : 4));
    if (k.empty() || k.size() > 3 || !std::all_of(k.begin(), k.end(), ::isdigit)) continue;
    if (gz && std::stoi(k) >= 1 && std::stoi(k) <= (prob ? classes : corrected))
      continue;  // overwritten below
    if (fs::remove(e.path(), ec)) gone.push_back(n);
  }
  if (!gone.empty()) {
    std::sort(gone.begin(), gone.end());
    std::string list;
    for (const auto& n : gone) list += (list.empty() ? "" : ", ") + n;
    warn(dir + ": removed " + std::to_string(gone.size()) + " map(s) of an earlier run (" + list +
         ")");
  }
}

}  // namespace

std::string classification_report(const Classification& c) {
  nlohmann::json j;
  j["device"] = c.device;
  j["channels"] = c.channels;
  j["classes"] = c.classes;
  j["masked_voxels"] = c.masked_voxels;
  j["excluded_nonfinite_voxels"] = c.excluded_nonfinite;
  j["iterations"] = c.iterations;
  j["converged"] = c.converged;
  j["log_likelihood"] = c.log_likelihood;
  const auto& o = c.options;
  j["options"] = {{"covariance", covariance_name(o.covariance)},
                  {"weighting", weighting_name(o.neighbourhood.weighting)},
                  {"strength", o.neighbourhood.strength},
                  {"connectivity", o.neighbourhood.connectivity},
                  {"include_self", o.neighbourhood.include_self},
                  {"distance_weighted", o.neighbourhood.distance_weighted},
                  {"max_iterations", o.max_iterations},
                  {"tolerance", o.tolerance},
                  {"covariance_floor", o.covariance_floor},
                  {"seed", o.seed},
                  {"init_subsample", o.init_subsample},
                  {"init", init_name(o.init)},
                  {"init_restarts", o.init_restarts},
                  {"bias", bias_name(o.bias)},
                  {"bias_order", o.bias_order},
                  {"bias_field", o.bias_shared ? "shared" : "per-channel"},
                  {"outliers", outlier_name(o.outliers.mode)},
                  {"outlier_tail", o.outliers.tail},
                  {"outlier_margin", o.outliers.margin},
                  {"partial_volume", partial_volume_name(o.partial_volume)},
                  {"ensemble", ensemble_name(o.ensemble)}};
  for (const auto& m : c.model)
    j["model"].push_back({{"weight", m.weight}, {"mean", m.mean}, {"covariance", m.covariance}});
  if (!c.class_names.empty()) j["class_names"] = c.class_names;
  if (c.outlier.tried)
    j["outlier"] = {{"kept", c.outlier.kept},
                    {"channel", c.outlier.channel + 1},
                    {"fraction", c.outlier.fraction},
                    {"merged_atypical_class", c.outlier.merged_class},
                    {"voxels", c.outlier.voxels},
                    {"class", c.outlier.kept ? nlohmann::json(c.classes) : nlohmann::json()}};
  for (const auto& m : c.partial_volume)
    j["partial_volume"].push_back({{"classes", {m.classes[0] + 1, m.classes[1] + 1}},
                                   {"noise_separation", m.separation},
                                   {"kept", m.kept},
                                   {"weight", m.weight}});
  for (const auto& m : c.ensemble) {
    nlohmann::json e = {{"channels", nlohmann::json::array()},
                        {"used", m.used},
                        {"iterations", m.iterations},
                        {"seconds", m.seconds}};
    for (int ch : m.channels) e["channels"].push_back(ch + 1);
    if (!m.used) e["skipped"] = m.skipped;
    j["ensemble"].push_back(e);
  }
  j["init_channel"] = c.init_channel >= 0 ? nlohmann::json(c.init_channel + 1) : nlohmann::json();
  for (const auto& s : c.starts) {
    nlohmann::json e = {{"start", s.name},
                        {"log_likelihood", s.log_likelihood},
                        {"iterations", s.iterations},
                        {"chosen", s.chosen},
                        {"joined", s.joined}};
    if (s.channel >= 0) e["channel"] = s.channel + 1, e["entropy"] = s.entropy;
    j["starts"].push_back(e);
  }
  if (o.bias != BiasMode::Off) {
    nlohmann::json b = {{"kept", c.bias.kept},
                        {"shared", c.bias.shared},
                        {"log_likelihood_gain", c.bias.gain},
                        {"penalty", c.bias.penalty},
                        {"least_gain", c.bias.least_gain},
                        {"iterations", c.bias.iterations},
                        {"channels", nlohmann::json::array()}};
    for (size_t i = 0; i < c.bias.channels.size(); ++i)
      b["channels"].push_back({{"channel", c.bias.channels[i] + 1},
                               {"coefficients", c.bias.coefficients[i]},
                               {"multiplier_min", c.bias.range[i].first},
                               {"multiplier_max", c.bias.range[i].second}});
    j["bias_field"] = b;
  }
  for (const auto& cc : c.covariance_candidates)
    j["auto_covariance"].push_back({{"covariance", covariance_name(cc.covariance)},
                                    {"bic", cc.bic},
                                    {"icl", cc.icl},
                                    {"chosen", cc.covariance == o.covariance}});
  for (size_t i = 0; i < c.bic.size(); ++i)
    j["auto_classes"].push_back({{"classes", c.bic[i].first},
                                 {"bic", c.bic[i].second},
                                 {"icl", c.icl[i].second},
                                 {"chosen", c.bic[i].first == c.classes}});
  j["seconds"] = c.seconds;
  j["warnings"] = c.warnings;
  // The manifest: exactly this run's files, relative to the folder; readers of the folder
  // (probability_files) take the maps from here.
  for (int k = 0; k < c.classes; ++k)
    j["outputs"]["probabilities"].push_back("prob_" + std::to_string(k + 1) + ".nii.gz");
  for (size_t i = 0; i < c.corrected.size(); ++i)
    j["outputs"]["corrected"].push_back("corrected_" + std::to_string(i + 1) + ".nii.gz");
  j["outputs"]["labels"] = "labels.nii.gz";
  j["outputs"]["picture"] = "classes.png";
  return j.dump(2);
}

std::vector<std::string> write_classification(Device& device, const Classification& c,
                                              const std::string& dir,
                                              const std::vector<std::string>& names) {
  const ProbabilityType type = c.options.storage;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir + ": cannot create the output folder: " + ec.message());
  remove_stale_outputs(dir, c.classes, static_cast<int>(c.corrected.size()));
  std::vector<std::string> files;
  const int64_t G = c.grid.voxels();
  for (int k = 0; k < c.classes; ++k) {
    // The map's bytes straight from the probabilities (floats, or the quantised integers,
    // stored with scl_slope = 1 / scale so that readers see probabilities in [0, 1]; each
    // voxel's K values add up to the full scale exactly).
    Volume v;
    v.grid = c.grid;
    if (type == ProbabilityType::F32) {
      v.bytes.resize(G * sizeof(float));
      std::memcpy(v.bytes.data(), c.probabilities.data() + k * G, G * sizeof(float));
    } else if (type == ProbabilityType::U8) {
      v.type = DataType::U8;
      v.scl_slope = 1.0 / 255.0;
      v.bytes.resize(G);
      std::copy_n(c.quantised.begin() + k * G, G, v.bytes.begin());
    } else {
      v.type = DataType::U16;
      v.scl_slope = 1.0 / 65535.0;
      v.bytes.resize(G * sizeof(uint16_t));
      std::memcpy(v.bytes.data(), c.quantised.data() + k * G, G * sizeof(uint16_t));
    }
    files.push_back(dir + "/prob_" + std::to_string(k + 1) + ".nii.gz");
    write_nifti(files.back(), v);
  }
  for (size_t i = 0; i < c.corrected.size(); ++i) {
    files.push_back(dir + "/corrected_" + std::to_string(i + 1) + ".nii.gz");
    write_nifti(files.back(), c.corrected[i]);
  }
  files.push_back(dir + "/labels.nii.gz");
  write_nifti(files.back(), c.labels);
  files.push_back(dir + "/classes.png");
  write_image(files.back(), classes_picture(device, c, names.empty() ? c.class_names : names));
  files.push_back(dir + "/report.json");
  write_atomically(files.back(), [&](const std::string& tmp) {
    std::ofstream f(tmp);
    f << classification_report(c) << "\n";
    if (!f) throw Error(files.back() + ": write failed");
  });
  return files;
}

}  // namespace voxfuse
