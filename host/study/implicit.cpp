// Partial-volume fractions of implicit shapes (signed distance functions), the analytic
// scenes of the surface tests and benchmarks: a voxel is supersampled only where the
// surface can cross it, so a 256^3 sphere takes a fraction of a second.
#include <algorithm>
#include <cmath>

#include "core/parallel.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"

namespace voxfuse {

std::vector<float> implicit_fractions(const Grid& grid, const SignedDistance& sdf,
                                      int supersample) {
  if (supersample < 1 || supersample > 16)
    throw Error("implicit_fractions: supersample " + std::to_string(supersample) +
                " (1 to 16 supported)");
  // Half the voxel's world-space diagonal: a centre farther than that from the surface
  // means the whole voxel is on one side.
  const auto& A = grid.affine;
  double diag2 = 0;
  for (int r = 0; r < 3; ++r) {
    const double d = std::fabs(A[4 * r]) + std::fabs(A[4 * r + 1]) + std::fabs(A[4 * r + 2]);
    diag2 += d * d;
  }
  const double reach = 0.5 * std::sqrt(diag2);
  const int S = supersample;
  std::vector<float> out(static_cast<size_t>(grid.voxels()));

  // z-slabs on the hardware threads; every voxel depends only on its own position.
  auto slab = [&](int64_t z0, int64_t z1) {
    for (int64_t z = z0; z < z1; ++z)
      for (int64_t y = 0; y < grid.dims[1]; ++y)
        for (int64_t x = 0; x < grid.dims[0]; ++x) {
          const double d = sdf(grid.world(double(x), double(y), double(z)));
          float f = d < 0 ? 1.0f : 0.0f;
          if (std::fabs(d) <= reach) {
            int inside = 0;
            for (int k = 0; k < S; ++k)
              for (int j = 0; j < S; ++j)
                for (int i = 0; i < S; ++i)
                  inside += sdf(grid.world(x - 0.5 + (i + 0.5) / S, y - 0.5 + (j + 0.5) / S,
                                           z - 0.5 + (k + 0.5) / S)) < 0;
            f = static_cast<float>(inside) / static_cast<float>(S * S * S);
          }
          out[grid.index(x, y, z)] = f;
        }
  };
  parallel_slabs(grid.dims[2], slab);
  return out;
}

SignedDistance sphere_distance(const std::array<double, 3>& c, double radius) {
  return [c, radius](const std::array<double, 3>& p) {
    return std::hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]) - radius;
  };
}

SignedDistance torus_distance(const std::array<double, 3>& c, double R, double r) {
  return [c, R, r](const std::array<double, 3>& p) {
    const double q = std::hypot(p[0] - c[0], p[1] - c[1]) - R;
    return std::hypot(q, p[2] - c[2]) - r;
  };
}

}  // namespace voxfuse
