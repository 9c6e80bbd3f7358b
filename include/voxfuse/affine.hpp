// Affine algebra on voxel-to-world matrices (volume.hpp's Affine): products, inverses,
// points, and the world box of a grid.
#pragma once

#include <array>

#include "voxfuse/volume.hpp"

namespace voxfuse {

/// a * b (b applied first).
Affine affine_multiply(const Affine& a, const Affine& b);
/// The inverse of an affine (last row 0 0 0 1); throws Error when it is singular.
Affine affine_inverse(const Affine& a);
/// m applied to the point p.
std::array<double, 3> affine_apply(const Affine& m, const std::array<double, 3>& p);
/// The world box (mm) of a grid's voxels, the outer corners of its outer voxels: {min, max}.
std::array<std::array<double, 3>, 2> world_box(const Grid& g);

}  // namespace voxfuse
