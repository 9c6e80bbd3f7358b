// The marching-cubes parameters (kernels/common/mc_shared.h's McParams) that the device
// pipeline and both scalar references use, checked once here.
#include "surfaces/mc_params.hpp"

#include <cmath>
#include <string>

#include "voxfuse/errors.hpp"

namespace voxfuse {

static_assert(sizeof(McParams) == 160, "McParams must match the OpenCL layout");

namespace mc_detail {

McParams make_params(const Grid& grid, const SurfaceOptions& options) {
  // The grid: at least one voxel, and few enough cells for 32-bit vertex indices (each cell
  // owns at most three vertices).
  for (int a = 0; a < 3; ++a)
    if (grid.dims[a] < 1)
      throw Error("surfaces: the grid has no voxels along axis " + std::to_string(a));
  const double cells = double(grid.dims[0] + 1) * double(grid.dims[1] + 1) * (grid.dims[2] + 1);
  if (cells > double(1u << 30))
    throw Error("surfaces: grid too large for marching cubes (" + std::to_string(cells) +
                " cells, at most 2^30)");
  if (!std::isfinite(options.iso)) throw Error("surfaces: the iso-value is not a finite number");

  McParams p{};
  for (int a = 0; a < 3; ++a) {
    p.dims[a] = static_cast<vf_int>(grid.dims[a]);
    p.cells[a] = p.dims[a] + 1;
  }
  p.cell_count = static_cast<vf_uint>(cells);
  p.rows = static_cast<vf_uint>(p.cells[1]) * static_cast<vf_uint>(p.cells[2]);
  p.row_words = (p.cells[0] + 1 + 31) / 32;  // padded samples per row: cells[0] + 1
  p.iso = options.iso;
  // Padding: no material beyond the volume (0 for probabilities), always below iso.
  p.outside = options.iso > 0 ? 0.0f : options.iso - 1.0f;

  // The affine and the inverse transpose of its linear part (normals transform by it).
  const auto& A = grid.affine;
  auto m = [&](int r, int c) { return A[4 * r + c]; };
  const double det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) -
                     m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0)) +
                     m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
  if (!(std::fabs(det) > 1e-12)) throw Error("surfaces: the grid's affine is singular");
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) p.affine[4 * r + c] = static_cast<float>(m(r, c));
  // inverse(A)^T = cofactor(A) / det.
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const int r1 = (r + 1) % 3, r2 = (r + 2) % 3, c1 = (c + 1) % 3, c2 = (c + 2) % 3;
      p.normal_matrix[4 * r + c] =
          static_cast<float>((m(r1, c1) * m(r2, c2) - m(r1, c2) * m(r2, c1)) / det);
    }
  p.flip = det < 0 ? 1 : 0;
  return p;
}

McParams make_params(const Grid& grid, const SurfaceOptions& options, size_t values) {
  const McParams p = make_params(grid, options);  // the grid first
  if (values != static_cast<size_t>(grid.voxels()))
    throw Error("surfaces: " + std::to_string(values) + " values for a grid of " +
                std::to_string(grid.voxels()) + " voxels");
  return p;
}

void check_mesh_size(double vertices, double triangles) {
  if (vertices * 3 >= 4294967296.0 || triangles * 3 >= 4294967296.0)
    throw Error("surfaces: the surface is too large for 32-bit indices (" +
                std::to_string(static_cast<unsigned long long>(vertices)) + " vertices, " +
                std::to_string(static_cast<unsigned long long>(triangles)) + " triangles)");
}

}  // namespace mc_detail

}  // namespace voxfuse
