// Classic marching cubes, cell by cell (Lorensen & Cline): every cell's case from the inside
// bits of its 8 corners, vertices of each cell's owned edges in cell order, then triangles
// in cell order. An independent scalar check of the flying-edges pipeline's topology: the
// same cases and edge vertices (kernels/common/mc_shared.h), found another way, in another
// order.
#include <cmath>
#include <string>

#include "surfaces/mc_params.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

Mesh marching_cubes_classic(const Grid& grid, const std::vector<float>& values,
                            const SurfaceOptions& options) {
  const McParams p = mc_detail::make_params(grid, options, values.size());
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
