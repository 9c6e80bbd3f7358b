// Internal to host/surfaces: the marching-cubes parameters shared by the device pipeline and
// the scalar references, and the work decomposition of the device kernels.
#pragma once

#include "common/mc_shared.h"
#include "voxfuse/surfaces.hpp"

namespace voxfuse::mc_detail {

/// Work items (x-rows) per group of the row kernels (fe_bits, fe_counts, fe_emit; the driver
/// may be given smaller groups), and the compiled group of the row scan (mc_scan_rows).
constexpr int kRowGroup = 64, kScanGroup = 256;

/// Checks grid and options and fills McParams; throws Error on bad input (empty grid,
/// non-finite iso, singular affine, grid too large for 32-bit vertex indices).
McParams make_params(const Grid& grid, const SurfaceOptions& options);

/// make_params, then Error unless there is one value per voxel of grid.
McParams make_params(const Grid& grid, const SurfaceOptions& options, size_t values);

/// Throws Error when a mesh of this many vertices and triangles cannot be indexed in 32 bits.
void check_mesh_size(double vertices, double triangles);

}  // namespace voxfuse::mc_detail
