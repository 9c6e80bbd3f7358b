// Internal to host/surfaces: the marching-cubes parameters shared by the device pipeline and
// the scalar reference, and the work decomposition both follow.
#pragma once

#include "common/mc_shared.h"
#include "voxfuse/surfaces.hpp"

namespace voxfuse::mc_detail {

/// Work items per group and cells per work item of the device kernels (a block of cells
/// is kGroup * kChunk); kScanGroup items scan the block totals.
constexpr int kGroup = 64, kChunk = 16, kScanGroup = 256;

/// Checks grid and options and fills McParams; throws Error on bad input (empty grid,
/// non-finite iso, singular affine, grid too large for 32-bit vertex indices).
McParams make_params(const Grid& grid, const SurfaceOptions& options);

}  // namespace voxfuse::mc_detail
