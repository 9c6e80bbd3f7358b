// Command-line options that shape the phantom, shared by `phantom` and `demo`.
#pragma once

#include <CLI/CLI.hpp>

#include "cli/option_checks.hpp"
#include "voxfuse/phantom.hpp"

namespace voxfuse::cli {

struct PhantomOptions {
  PhantomParams params;
  std::string out;
};

inline void add_phantom_options(CLI::App* cmd, PhantomOptions& o) {
  cmd->add_option("-o,--out", o.out, "Output folder")->capture_default_str();
  // std::array options already take three values; ->expected(3) would ask for 3 x 3.
  cmd->add_option("--dims", o.params.dims, "Grid size X Y Z")
      ->check(in(limits::kPhantomDims))
      ->capture_default_str();
  cmd->add_option("--spacing", o.params.spacing, "Voxel spacing X Y Z in mm")
      ->check(in(limits::kPhantomSpacing))
      ->capture_default_str();
  cmd->add_option("--seed", o.params.seed, "Noise seed")->capture_default_str();
  cmd->add_option("--noise", o.params.noise_hu, "Gaussian noise sd in HU")
      ->check(in(limits::kPhantomNoise))
      ->capture_default_str();
  cmd->add_option("--bias", o.params.bias, "Smooth multiplicative bias amplitude (0.1 = 10%)")
      ->check(in(limits::kPhantomBias))
      ->capture_default_str();
  cmd->add_option("--contrast", o.params.contrast,
                  "Scale of the differences between tissue HU (1 = the built-in table)")
      ->check(in(limits::kPhantomContrast))
      ->capture_default_str();
  cmd->add_option("--supersample", o.params.supersample,
                  "Sub-samples per axis for partial-volume fractions")
      ->check(in(limits::kPhantomSupersample))
      ->capture_default_str();
}

}  // namespace voxfuse::cli
