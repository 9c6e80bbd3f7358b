// Command-line options that shape the phantom, shared by `phantom` and `demo`.
#pragma once

#include <CLI/CLI.hpp>

#include "voxfuse/phantom.hpp"

namespace voxfuse::cli {

struct PhantomOptions {
  PhantomParams params;
  std::string out;
};

inline void add_phantom_options(CLI::App* cmd, PhantomOptions& o) {
  cmd->add_option("-o,--out", o.out, "Output folder")->capture_default_str();
  // std::array options already take three values; ->expected(3) would ask for 3 x 3.
  cmd->add_option("--dims", o.params.dims, "Grid size X Y Z")->capture_default_str();
  cmd->add_option("--spacing", o.params.spacing, "Voxel spacing X Y Z in mm")
      ->capture_default_str();
  cmd->add_option("--seed", o.params.seed, "Noise seed")->capture_default_str();
  cmd->add_option("--noise", o.params.noise_hu, "Gaussian noise sd in HU")->capture_default_str();
  cmd->add_option("--bias", o.params.bias, "Smooth multiplicative bias amplitude (0.1 = 10%)")
      ->capture_default_str();
  cmd->add_option("--contrast", o.params.contrast,
                  "Scale of the differences between tissue HU (1 = the built-in table)")
      ->capture_default_str();
  cmd->add_option("--supersample", o.params.supersample,
                  "Sub-samples per axis for partial-volume fractions")
      ->capture_default_str();
}

}  // namespace voxfuse::cli
