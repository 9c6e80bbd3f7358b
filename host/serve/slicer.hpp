// The viewer's linked 2D slices: the first cluster's channels and probabilities held on the
// host, cut into axis-aligned slices (one pixel per voxel, the labels or one probability as
// an overlay) and probed voxel by voxel.
#pragma once

#include <array>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "voxfuse/io.hpp"
#include "voxfuse/scene.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse::serve {

/// What a slice shows under the channel's grey values.
struct SliceOverlay {
  enum Kind { None, Labels, Probability } kind = None;
  int material = 0;       ///< Probability: which
  float opacity = 0.45f;  ///< of the label colour (Labels) or of colour * p (Probability)
};

class Slicer {
 public:
  /// Reads the cluster's channel and probability volumes (they must share one grid; throws
  /// Error naming the file that does not). A cluster of probabilities only shows the labels
  /// over the density-free grey of the first probability.
  explicit Slicer(const SceneCluster& cluster);

  const Grid& grid() const { return grid_; }
  /// Channel c's values (x fastest).
  const std::vector<float>& channel(int c) const { return channels_.at(c); }
  /// Grid, channel names, materials (name, colour) for the page.
  nlohmann::json info() const;
  /// Slice `index` across `axis` (0: x / sagittal, 1: y / coronal, 2: z / axial) of channel
  /// `channel`, windowed to its in-volume 1st..99th percentile. The image's columns run
  /// along the lower remaining axis, its rows along the upper one from the top down (row 0 at
  /// the largest index), so a RAS volume's axial slice has anterior at the top. Throws Error
  /// on an axis, index, channel or material out of range.
  Image slice(int axis, int64_t index, int channel, const SliceOverlay& overlay) const;
  /// The values at voxel (i, j, k): channels, probabilities, label (the most probable
  /// material, or none without probabilities) and the voxel's world position.
  nlohmann::json probe(const std::array<int64_t, 3>& voxel) const;
  /// The voxel holding world point w (nearest centre), or nothing outside the grid.
  std::optional<std::array<int64_t, 3>> voxel_of(const std::array<double, 3>& w) const;

 private:
  Grid grid_;
  std::array<double, 12> world_to_voxel_{};  ///< rows 0..2 of the inverse affine
  std::vector<std::string> channel_names_, material_names_;
  std::vector<std::array<float, 3>> colours_;
  std::vector<std::vector<float>> channels_, probs_;
  std::vector<std::array<float, 2>> windows_;  ///< per channel
  std::vector<int16_t> labels_;                ///< argmax material, -1: none
};

}  // namespace voxfuse::serve
