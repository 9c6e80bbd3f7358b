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

/// The probability volumes of a folder, in class order: the files its report.json lists
/// (`classify` writes that manifest, and readers use nothing else, so maps of an earlier run
/// in the same folder are never mixed in; a listed file that is missing is an Error); without
/// one, prob_<k> (or probability_<k>) by class number, else the phantom's fraction_<tissue>
/// in label order. Throws Error when there are none.
std::vector<std::string> probability_files(const std::string& dir);
/// The tissue a probability file holds: "lesion" for the outlier class of a classification
/// whose report names it so, else its stem after the prefix ("fraction_cortex", "prob_2").
std::string tissue_of(const std::string& path);

}  // namespace voxfuse
