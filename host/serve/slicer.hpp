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

/// How one anatomical plane is cut from the voxel grid: the voxel axis across it, and the
/// voxel axes its columns and rows run along. A pixel (c, r) is voxel index `flip ? n-1-c : c`
/// along the column axis and `flip ? n-1-r : r` along the row axis.
struct SlicePlane {
  std::string name;  ///< sagittal, coronal, axial
  int axis = 0;      ///< voxel axis nearest the plane's normal (world x, y, z)
  int column_axis = 1, row_axis = 2;
  bool column_flip = false, row_flip = true;
};

/// The planes of a grid, from its affine: each voxel axis is matched to the world axis it
/// points along most (the permutation with the largest summed cosines), and each plane is
/// shown as a RAS volume's would be — sagittal with anterior to the right and superior up,
/// coronal and axial with the subject's right to the right (neurological convention),
/// superior or anterior up — whatever the grid's storage order (LAS, LPS, oblique).
std::array<SlicePlane, 3> slice_planes(const Affine& affine);

class Slicer {
 public:
  /// Reads the cluster's channel and probability volumes onto one grid (cluster_study: on
  /// their own grids in one world frame, resampled on `device` onto the cluster's reference
  /// grid; throws Error naming the file that does not fit). A cluster of probabilities only
  /// shows the labels over the density-free grey of the first probability.
  Slicer(const SceneCluster& cluster, Device& device);

  const Grid& grid() const { return grid_; }
  /// Channel c's values (x fastest).
  const std::vector<float>& channel(int c) const { return channels_.at(c); }
  /// Grid, channel names, materials (name, colour) for the page.
  nlohmann::json info() const;
  const std::array<SlicePlane, 3>& planes() const { return planes_; }
  /// Slice `index` (along the plane's voxel axis) of `plane` (0: sagittal, 1: coronal, 2:
  /// axial; see slice_planes) of channel `channel`, windowed to its in-volume 1st..99th
  /// percentile. Throws Error on a plane, index, channel or material out of range.
  Image slice(int plane, int64_t index, int channel, const SliceOverlay& overlay) const;
  /// The values at voxel (i, j, k): channels, probabilities, label (the most probable
  /// material, or none without probabilities) and the voxel's world position.
  nlohmann::json probe(const std::array<int64_t, 3>& voxel) const;
  /// The voxel holding world point w (nearest centre), or nothing outside the grid.
  std::optional<std::array<int64_t, 3>> voxel_of(const std::array<double, 3>& w) const;

 private:
  Grid grid_;
  std::array<SlicePlane, 3> planes_;
  std::array<double, 12> world_to_voxel_{};  ///< rows 0..2 of the inverse affine
  std::vector<std::string> channel_names_, material_names_;
  std::vector<std::array<float, 3>> colours_;
  std::vector<std::vector<float>> channels_, probs_;
  std::vector<std::array<float, 2>> windows_;  ///< per channel
  std::vector<int16_t> labels_;                ///< argmax material, -1: none
};

}  // namespace voxfuse::serve
