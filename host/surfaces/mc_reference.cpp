// The scalar C++ reference of the marching-cubes pipeline (kernels/mc_*.cl): the same shared
// functions (kernels/common/mc_shared.h) in the same cell order, so the device result must
// match it vertex for vertex; plus the parameter set-up both use.
#include <cmath>
#include <string>

#include "surfaces/mc_params.hpp"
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
  const vf_uint block = kGroup * kChunk;
  p.blocks = (p.cell_count + block - 1) / block;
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

}  // namespace mc_detail

Mesh marching_cubes_reference(const Grid& grid, const std::vector<float>& values,
                              const SurfaceOptions& options) {
  const McParams p = mc_detail::make_params(grid, options);
  if (values.size() != static_cast<size_t>(grid.voxels()))
    throw Error("surfaces: " + std::to_string(values.size()) + " values for a grid of " +
                std::to_string(grid.voxels()) + " voxels");
  const float* vol = values.data();

  // Step 1: inside bits of the padded samples, then every cell's case.
  const vf_int cx = p.cells[0], cy = p.cells[1], cz = p.cells[2];
  std::vector<unsigned char> inside(size_t(cx + 1) * (cy + 1) * (cz + 1));
  for (vf_int Z = 0, i = 0; Z <= cz; ++Z)
    for (vf_int Y = 0; Y <= cy; ++Y)
      for (vf_int X = 0; X <= cx; ++X, ++i)
        inside[i] = vf_mc_inside(vol, p.dims[0], p.dims[1], p.dims[2], p.iso, p.outside, X, Y, Z);
  std::vector<unsigned char> cases(p.cell_count);
  for (vf_int Z = 0, c = 0; Z < cz; ++Z)
    for (vf_int Y = 0; Y < cy; ++Y)
      for (vf_int X = 0; X < cx; ++X, ++c)
        cases[c] = static_cast<unsigned char>(vf_mc_case_of(inside.data(), cx, cy, X, Y, Z));

  // Step 2: vertices of owned edges in cell order, each cell's first vertex recorded.
  Mesh mesh;
  std::vector<vf_uint> vbase(p.cell_count);
  vf_uint next = 0;
  for (vf_uint c = 0; c < p.cell_count; ++c) {
    vbase[c] = next;
    if (vf_mc_vertex_count(cases[c]) == 0) continue;
    vf_int xyz[3];
    vf_mc_cell_coords(&p, c, xyz);
    for (int a = 0; a < 3; ++a) {
      if (!vf_mc_owned_crossing(cases[c], a)) continue;
      float pos[3], nrm[3];
      vf_mc_vertex(vol, &p, xyz, a, pos, nrm);
      mesh.positions.insert(mesh.positions.end(), pos, pos + 3);
      mesh.normals.insert(mesh.normals.end(), nrm, nrm + 3);
      ++next;
    }
  }

  // Step 3: triangles in cell order, indexing the shared vertices.
  for (vf_uint c = 0; c < p.cell_count; ++c)
    for (int t = 0; t < vf_mc_tri_count[cases[c]]; ++t) {
      vf_uint tri[3];
      vf_mc_triangle(cases.data(), vbase.data(), &p, c, cases[c], t, tri);
      mesh.indices.insert(mesh.indices.end(), tri, tri + 3);
    }
  return mesh;
}

}  // namespace voxfuse
