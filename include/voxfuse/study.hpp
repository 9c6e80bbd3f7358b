// A study: N aligned channels on one grid (the vectorial volume), with an optional mask.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "voxfuse/io.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse {

struct Study {
  Grid grid;
  std::vector<Volume> channels;    ///< native types kept
  std::vector<std::string> names;  ///< one per channel (file stem or phase name)
  std::optional<Volume> mask;      ///< non-zero = inside

  size_t channel_count() const { return channels.size(); }
  /// Channel-interleaved floats (voxel-major: x[v*n + c]) for kernels.
  std::vector<float> interleaved() const;
  /// 1 inside the mask (or everywhere without one), 0 outside.
  std::vector<uint8_t> mask_bytes() const;
};

struct StudyOptions {
  double tolerance_mm = 1e-3;       ///< spacing and affine must agree within this
  std::optional<RawSpec> raw_spec;  ///< layout for raw files without a sidecar
};

/// Checks that b lies on a's grid; throws Error naming both files and the difference.
void check_aligned(const Volume& a, const Volume& b, double tolerance_mm);

/// Reads paths as channels (and mask_path if non-empty) and checks they share one grid.
Study load_study(const std::vector<std::string>& paths, const std::string& mask_path = "",
                 const StudyOptions& options = {});
/// Assembles already-read volumes; the same checks as load_study.
Study make_study(std::vector<Volume> channels, std::vector<std::string> names,
                 std::optional<Volume> mask = std::nullopt, double tolerance_mm = 1e-3);

}  // namespace voxfuse
