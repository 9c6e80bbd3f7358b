// Seeded degradation of a study for stability sweeps: Gaussian noise and a smooth
// multiplicative bias field, with the same formulas as bench/peers/common.py.
#pragma once

#include <cstdint>

#include "voxfuse/study.hpp"

namespace voxfuse {

struct Degradation {
  double noise_pct = 0;  ///< noise sd as a percentage of each channel's in-mask 99th percentile
  double bias_pct = 0;   ///< bias amplitude: b = 1 + bias_pct/100 * f, f in [-1, 1]
  uint64_t seed = 1;
};

/// The smooth field f(i, j, k) = (cos(pi u_i) + cos(pi u_j) + cos(pi u_k)) / 3, u = m / (n - 1).
double bias_shape(const Grid& g, int64_t i, int64_t j, int64_t k);

/// A copy of the study with every in-mask voxel replaced by x * b + sd_c * z (f32 channels);
/// z from a counter-based generator keyed by seed, channel and voxel. Needs a mask.
Study degrade(const Study& study, const Degradation& d);

}  // namespace voxfuse
