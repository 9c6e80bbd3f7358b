// Partial-volume sampling of the phantom's anatomy on a voxel grid: pure voxels from a
// corner test, the others supersampled; fractions per tissue and argmax labels.
#include <cstdint>
#include <vector>

#include "study/phantom_geometry.hpp"
#include "voxfuse/phantom.hpp"

namespace voxfuse::phantom {
namespace {

/// Canonical-frame coordinates along one axis of n voxels: centres, corners (n + 1) and
/// S sub-voxel centres per voxel (n * S).
struct AxisSamples {
  std::vector<double> centre, corner, sub;
  AxisSamples(int64_t n, double spacing, int s, double to_canonical) {
    const double origin = -0.5 * double(n - 1) * spacing;
    for (int64_t i = 0; i < n; ++i) centre.push_back((origin + i * spacing) * to_canonical);
    for (int64_t i = 0; i <= n; ++i)
      corner.push_back((origin + (i - 0.5) * spacing) * to_canonical);
    for (int64_t i = 0; i < n; ++i)
      for (int k = 0; k < s; ++k)
        sub.push_back((origin + (i - 0.5 + (k + 0.5) / s) * spacing) * to_canonical);
  }
};

}  // namespace

Sampled sample_fractions(const Grid& grid, int s, bool skip_pure) {
  // Coordinates are precomputed per axis in the canonical frame, so a sample costs only
  // the label lookup.
  const int64_t nx = grid.dims[0], ny = grid.dims[1], nz = grid.dims[2], n = grid.voxels();
  Anatomy anatomy({nx * grid.spacing[0], ny * grid.spacing[1], nz * grid.spacing[2]});
  const Vec3& k = anatomy.to_canonical();
  const AxisSamples ax(nx, grid.spacing[0], s, k.x), ay(ny, grid.spacing[1], s, k.y),
      az(nz, grid.spacing[2], s, k.z);

  // Labels at the voxel corners, one (nx+1) x (ny+1) lattice per corner plane.
  const int64_t cx = nx + 1, cy = ny + 1;
  std::vector<uint8_t> corners(cx * cy * (nz + 1));
  parallel_slabs(nz + 1, [&](int64_t z0, int64_t z1) {
    for (int64_t z = z0; z < z1; ++z)
      for (int64_t y = 0; y < cy; ++y)
        for (int64_t x = 0; x < cx; ++x)
          corners[x + cx * (y + cy * z)] =
              uint8_t(anatomy.label_canonical({ax.corner[x], ay.corner[y], az.corner[z]}));
  });

  // Each voxel writes only its own entries, so the slabs need no locking and the result
  // does not depend on the thread count.
  Sampled out;
  out.fractions.assign(kPhantomTissues, std::vector<float>(n, 0.0f));
  out.labels.assign(n, 0);
  const int s3 = s * s * s;
  parallel_slabs(nz, [&](int64_t z0, int64_t z1) {
    for (int64_t z = z0; z < z1; ++z)
      for (int64_t y = 0; y < ny; ++y)
        for (int64_t x = 0; x < nx; ++x) {
          const int64_t v = grid.index(x, y, z);
          const int centre = anatomy.label_canonical({ax.centre[x], ay.centre[y], az.centre[z]});
          // A voxel whose centre and 8 corners agree is pure.
          bool pure = skip_pure;
          for (int c = 0; c < 8 && pure; ++c)
            pure =
                corners[(x + (c & 1)) + cx * ((y + (c >> 1 & 1)) + cy * (z + (c >> 2)))] == centre;
          if (pure) {
            out.fractions[centre][v] = 1.0f;
            out.labels[v] = uint8_t(centre);
            continue;
          }
          // Otherwise count the tissue of each sub-voxel sample.
          int counts[kPhantomTissues] = {0, 0, 0, 0, 0};
          for (int sz = 0; sz < s; ++sz)
            for (int sy = 0; sy < s; ++sy)
              for (int sx = 0; sx < s; ++sx)
                ++counts[anatomy.label_canonical(
                    {ax.sub[x * s + sx], ay.sub[y * s + sy], az.sub[z * s + sz]})];
          // Fractions count / s^3; the label is the first tissue with the largest count.
          int best = 0;
          for (int t = 0; t < kPhantomTissues; ++t) {
            out.fractions[t][v] = float(counts[t]) / float(s3);
            if (counts[t] > counts[best]) best = t;
          }
          out.labels[v] = uint8_t(best);
        }
  });
  return out;
}

}  // namespace voxfuse::phantom
