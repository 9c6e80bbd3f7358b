// The viewer's linked slices: host copies of the first cluster's volumes, cut and probed.
#include "serve/slicer.hpp"

#include <algorithm>
#include <cmath>

#include "voxfuse/errors.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse::serve {
namespace {

using nlohmann::json;

// The 1st and 99th percentile of the finite values (a flat or empty volume gets a unit
// window so that the grey stays defined).
std::array<float, 2> window_of(const std::vector<float>& v) {
  std::vector<float> f;
  f.reserve(v.size());
  for (float x : v)
    if (std::isfinite(x)) f.push_back(x);
  if (f.empty()) return {0.0f, 1.0f};
  auto at = [&](double q) {
    const size_t i = static_cast<size_t>(q * (f.size() - 1));
    std::nth_element(f.begin(), f.begin() + i, f.end());
    return f[i];
  };
  const float lo = at(0.01), hi = at(0.99);
  return hi > lo ? std::array<float, 2>{lo, hi} : std::array<float, 2>{lo, lo + 1.0f};
}

// Rows 0..2 of the inverse of a 4x4 affine (row-major) whose last row is 0 0 0 1.
std::array<double, 12> invert_affine(const Affine& a) {
  const double m00 = a[0], m01 = a[1], m02 = a[2], m10 = a[4], m11 = a[5], m12 = a[6], m20 = a[8],
               m21 = a[9], m22 = a[10];
  const double c00 = m11 * m22 - m12 * m21, c01 = m02 * m21 - m01 * m22,
               c02 = m01 * m12 - m02 * m11;
  const double c10 = m12 * m20 - m10 * m22, c11 = m00 * m22 - m02 * m20,
               c12 = m02 * m10 - m00 * m12;
  const double c20 = m10 * m21 - m11 * m20, c21 = m01 * m20 - m00 * m21,
               c22 = m00 * m11 - m01 * m10;
  const double det = m00 * c00 + m01 * c10 + m02 * c20;
  const double inv[9] = {c00 / det, c01 / det, c02 / det, c10 / det, c11 / det,
                         c12 / det, c20 / det, c21 / det, c22 / det};
  std::array<double, 12> r{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r[i * 4 + j] = inv[i * 3 + j];
    r[i * 4 + 3] = -(inv[i * 3] * a[3] + inv[i * 3 + 1] * a[7] + inv[i * 3 + 2] * a[11]);
  }
  return r;
}

}  // namespace

std::array<SlicePlane, 3> slice_planes(const Affine& a) {
  // cosine[v][w]: voxel axis v's direction against world axis w.
  double cosine[3][3];
  for (int v = 0; v < 3; ++v) {
    const double d[3] = {a[v], a[4 + v], a[8 + v]};
    const double n = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int w = 0; w < 3; ++w) cosine[v][w] = n > 0 ? d[w] / n : (v == w ? 1.0 : 0.0);
  }
  std::array<int, 3> world_of = {0, 1, 2}, best = world_of;
  double best_sum = -1;
  do {
    double sum = 0;
    for (int v = 0; v < 3; ++v) sum += std::abs(cosine[v][world_of[v]]);
    if (sum > best_sum + 1e-12) best_sum = sum, best = world_of;
  } while (std::next_permutation(world_of.begin(), world_of.end()));
  int voxel_of[3];
  bool positive[3];
  for (int v = 0; v < 3; ++v) voxel_of[best[v]] = v, positive[best[v]] = cosine[v][best[v]] >= 0;
  // Per plane (normal world x, y, z): the world axes of its columns (to the right) and rows
  // (up).
  static const char* names[3] = {"sagittal", "coronal", "axial"};
  static const int columns[3] = {1, 0, 0}, rows[3] = {2, 2, 1};
  std::array<SlicePlane, 3> planes;
  for (int w = 0; w < 3; ++w) {
    SlicePlane& p = planes[w];
    p.name = names[w];
    p.axis = voxel_of[w];
    p.column_axis = voxel_of[columns[w]];
    p.column_flip = !positive[columns[w]];
    p.row_axis = voxel_of[rows[w]];
    p.row_flip = positive[rows[w]];  // row 0 at the top: the largest world coordinate
  }
  return planes;
}

Slicer::Slicer(const SceneCluster& cluster, Device& device) {
  // The objects (channels) and the probabilities on one grid: the objects' study's, as the
  // renderer's (on their own grids: resampled onto the cluster's reference grid), the
  // probabilities onto it.
  std::vector<std::string> objects, probs = cluster.prob_files;
  for (const auto& o : cluster.objects) objects.push_back(o.file);
  if (objects.empty() && probs.empty()) throw Error(cluster.path + ": no volume to slice");
  std::vector<Volume> vols;
  if (!objects.empty()) vols = cluster_study(device, cluster, objects).channels;
  if (!probs.empty()) {
    const Grid onto = vols.empty() ? Grid{} : vols[0].grid;
    for (Volume& v : cluster_study(device, cluster, probs, vols.empty() ? nullptr : &onto).channels)
      vols.push_back(std::move(v));
  }
  grid_ = vols[0].grid;
  for (size_t k = 0; k < cluster.objects.size(); ++k) {
    channels_.push_back(vols[k].to_float());
    channel_names_.push_back(cluster.objects[k].name);
    windows_.push_back(window_of(channels_.back()));
  }
  for (size_t k = 0; k < cluster.prob_files.size(); ++k) {
    probs_.push_back(vols[objects.size() + k].to_float());
    material_names_.push_back(tissue_of(cluster.prob_files[k]));
    colours_.push_back(k < cluster.materials.size() ? cluster.materials[k].colour
                                                    : std::array<float, 3>{1, 1, 1});
  }
  world_to_voxel_ = invert_affine(grid_.affine);
  planes_ = slice_planes(grid_.affine);
  if (!probs_.empty()) {
    labels_.assign(grid_.voxels(), -1);
    for (int64_t i = 0; i < grid_.voxels(); ++i) {
      float best = 0;
      for (size_t k = 0; k < probs_.size(); ++k)
        if (probs_[k][i] > best) best = probs_[k][i], labels_[i] = static_cast<int16_t>(k);
    }
  }
}

json Slicer::info() const {
  json j;
  j["dims"] = grid_.dims;
  j["spacing"] = grid_.spacing;
  j["channels"] = channel_names_;
  j["planes"] = json::array();
  for (const SlicePlane& p : planes_)
    j["planes"].push_back({{"name", p.name},
                           {"axis", p.axis},
                           {"columns", {{"axis", p.column_axis}, {"flip", p.column_flip}}},
                           {"rows", {{"axis", p.row_axis}, {"flip", p.row_flip}}}});
  j["materials"] = json::array();
  for (size_t k = 0; k < material_names_.size(); ++k)
    j["materials"].push_back({{"name", material_names_[k]}, {"colour", colours_[k]}});
  return j;
}

Image Slicer::slice(int plane, int64_t index, int channel, const SliceOverlay& overlay) const {
  if (plane < 0 || plane > 2)
    throw Error("slice: axis " + std::to_string(plane) + " (0 sagittal, 1 coronal or 2 axial)");
  const SlicePlane& p = planes_[plane];
  if (index < 0 || index >= grid_.dims[p.axis])
    throw Error("slice: index " + std::to_string(index) + " outside 0.." +
                std::to_string(grid_.dims[p.axis] - 1) + " across the " + p.name + " plane");
  const int nch = static_cast<int>(channels_.size());
  if (nch > 0 && (channel < 0 || channel >= nch))
    throw Error("slice: channel " + std::to_string(channel) + " (0 to " + std::to_string(nch - 1) +
                ")");
  if (overlay.kind == SliceOverlay::Probability &&
      (overlay.material < 0 || overlay.material >= static_cast<int>(probs_.size())))
    throw Error("slice: probability " + std::to_string(overlay.material) + " (" +
                std::to_string(probs_.size()) + " materials)");
  if (overlay.kind == SliceOverlay::Labels && probs_.empty())
    throw Error("slice: labels need probabilities (serve --probs DIR)");
  Image img;
  img.width = static_cast<int>(grid_.dims[p.column_axis]);
  img.height = static_cast<int>(grid_.dims[p.row_axis]);
  img.rgba.assign(size_t(img.width) * img.height * 4, 0.0f);
  const std::vector<float>& grey = nch > 0 ? channels_[channel] : probs_[0];
  const std::array<float, 2> win = nch > 0 ? windows_[channel] : std::array<float, 2>{0, 1};
  const float o = std::clamp(overlay.opacity, 0.0f, 1.0f);
  for (int r = 0; r < img.height; ++r)
    for (int c = 0; c < img.width; ++c) {
      std::array<int64_t, 3> at;
      at[p.axis] = index;
      at[p.column_axis] = p.column_flip ? img.width - 1 - c : c;
      at[p.row_axis] = p.row_flip ? img.height - 1 - r : r;
      const int64_t i = grid_.index(at[0], at[1], at[2]);
      const float g = std::isfinite(grey[i])
                          ? std::clamp((grey[i] - win[0]) / (win[1] - win[0]), 0.0f, 1.0f)
                          : 0.0f;
      float rgb[3] = {g, g, g}, a = 0;
      const std::array<float, 3>* col = nullptr;
      if (overlay.kind == SliceOverlay::Labels && labels_[i] >= 0 &&
          material_names_[labels_[i]] != "background")
        col = &colours_[labels_[i]], a = o;
      else if (overlay.kind == SliceOverlay::Probability)
        col = &colours_[overlay.material],
        a = o * std::clamp(probs_[overlay.material][i], 0.0f, 1.0f);
      if (col)
        for (int e = 0; e < 3; ++e) rgb[e] = (1 - a) * rgb[e] + a * (*col)[e];
      float* px = &img.rgba[(size_t(r) * img.width + c) * 4];
      px[0] = rgb[0], px[1] = rgb[1], px[2] = rgb[2], px[3] = 1.0f;
    }
  return img;
}

json Slicer::probe(const std::array<int64_t, 3>& voxel) const {
  for (int a = 0; a < 3; ++a)
    if (voxel[a] < 0 || voxel[a] >= grid_.dims[a])
      throw Error("voxel: (" + std::to_string(voxel[0]) + ", " + std::to_string(voxel[1]) + ", " +
                  std::to_string(voxel[2]) + ") outside the grid");
  const int64_t i = grid_.index(voxel[0], voxel[1], voxel[2]);
  json j;
  j["voxel"] = voxel;
  j["world"] = grid_.world(double(voxel[0]), double(voxel[1]), double(voxel[2]));
  j["values"] = json::object();
  for (size_t c = 0; c < channels_.size(); ++c) {
    const float x = channels_[c][i];
    j["values"][channel_names_[c]] = std::isfinite(x) ? json(x) : json(nullptr);
  }
  j["probabilities"] = json::object();
  for (size_t k = 0; k < probs_.size(); ++k) j["probabilities"][material_names_[k]] = probs_[k][i];
  j["label"] =
      labels_.empty() || labels_[i] < 0 ? json(nullptr) : json(material_names_[labels_[i]]);
  return j;
}

std::optional<std::array<int64_t, 3>> Slicer::voxel_of(const std::array<double, 3>& w) const {
  std::array<int64_t, 3> v;
  for (int a = 0; a < 3; ++a) {
    const double* m = &world_to_voxel_[a * 4];
    const double x = m[0] * w[0] + m[1] * w[1] + m[2] * w[2] + m[3];
    if (!std::isfinite(x)) return std::nullopt;
    v[a] = static_cast<int64_t>(std::llround(x));
    if (v[a] < 0 || v[a] >= grid_.dims[a]) return std::nullopt;
  }
  return v;
}

}  // namespace voxfuse::serve
