// The options of commands that take volumes on their own grids (classify, render, info): one
// wording and one default each.
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace voxfuse::cli {

/// --interpolation: how other grids are resampled onto the reference grid (`help` says what
/// the command does with it).
inline void add_interpolation_option(
    CLI::App* cmd, std::string& interpolation,
    const char* help = "Resampling onto the reference grid: trilinear or sinc (Lanczos-3)") {
  cmd->add_option("--interpolation", interpolation, help)->capture_default_str();
}

/// --transform VOLUME=FILE (repeatable): a registration tool's affine composed into a volume's
/// voxel-to-world before the study is put together.
inline void add_transform_option(CLI::App* cmd, std::vector<std::string>& transforms) {
  cmd->add_option("--transform", transforms,
                  "VOLUME=FILE: compose a registration tool's affine into that volume's "
                  "voxel-to-world (ITK/ANTs .txt/.tfm/.mat, a 4x4 world matrix, or an FSL FLIRT "
                  ".mat as VOLUME=FILE,REFERENCE_IMAGE); repeatable");
}

/// --same-frame: the volumes share one world frame whatever their headers say.
inline void add_same_frame_flag(CLI::App* cmd, bool& same_frame) {
  cmd->add_flag("--same-frame", same_frame,
                "The volumes share one world frame whatever their DICOM frames of reference or "
                "NIfTI xform codes say");
}

}  // namespace voxfuse::cli
