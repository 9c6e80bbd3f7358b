// The options of commands that take volumes on their own grids (classify, render, info): one
// wording and one default each.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

namespace voxfuse::cli {

/// --interpolation: how other grids are resampled onto the reference grid.
inline void add_interpolation_option(CLI::App* cmd, std::string& interpolation) {
  cmd->add_option("--interpolation", interpolation,
                  "Resampling onto the reference grid: trilinear or sinc (Lanczos-3)")
      ->capture_default_str();
}

/// --same-frame: the volumes share one world frame whatever their headers say.
inline void add_same_frame_flag(CLI::App* cmd, bool& same_frame) {
  cmd->add_flag("--same-frame", same_frame,
                "The volumes share one world frame whatever their DICOM frames of reference or "
                "NIfTI xform codes say");
}

}  // namespace voxfuse::cli
