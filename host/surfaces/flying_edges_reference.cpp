// The scalar C++ reference of the flying-edges pipeline (kernels/flying_edges.cl, mc_scan.cl):
// the same per-row functions (kernels/common/flying_edges.h) over the rows in order and a
// serial prefix sum, so the device result must match it vertex for vertex.
#include <string>

#include "common/flying_edges.h"
#include "surfaces/mc_params.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse {

Mesh marching_cubes_reference(const Grid& grid, const std::vector<float>& values,
                              const SurfaceOptions& options) {
  const McParams p = mc_detail::make_params(grid, options, values.size());
  const float* vol = values.data();
  const vf_int cy = p.cells[1], cz = p.cells[2], W = p.row_words;

  // Pass 1: inside bits of every padded sample row.
  std::vector<vf_uint> bits(size_t(cy + 1) * (cz + 1) * W);
  for (vf_int Z = 0; Z <= cz; ++Z)
    for (vf_int Y = 0; Y <= cy; ++Y)
      vf_fe_row_bits(vol, &p, Y, Z, &bits[(size_t(Y) + size_t(cy + 1) * Z) * W]);

  // Pass 2 and the scan: each cell row's counts, then its first vertex of each axis and
  // first triangle, and the totals after them (mc_scan_rows' layout).
  std::vector<vf_uint> offsets(4 * (size_t(p.rows) + 1));
  double vertices = 0, triangles = 0;
  for (vf_uint r = 0; r < p.rows; ++r) {
    vf_uint c[4];
    vf_fe_row_counts(bits.data(), &p, vf_int(r % cy), vf_int(r / cy), c);
    const auto v = static_cast<vf_uint>(vertices), t = static_cast<vf_uint>(triangles);
    offsets[4 * r] = v;
    offsets[4 * r + 1] = v + c[0];
    offsets[4 * r + 2] = v + c[0] + c[1];
    offsets[4 * r + 3] = t;
    vertices += c[0] + c[1] + c[2];
    triangles += c[3];
    mc_detail::check_mesh_size(vertices, triangles);
  }
  offsets[4 * size_t(p.rows)] = static_cast<vf_uint>(vertices);
  offsets[4 * size_t(p.rows) + 3] = static_cast<vf_uint>(triangles);

  // Pass 3: every row's vertices and triangles at its offsets.
  Mesh mesh;
  if (triangles == 0) return mesh;
  mesh.positions.resize(size_t(vertices) * 3);
  mesh.normals.resize(size_t(vertices) * 3);
  mesh.indices.resize(size_t(triangles) * 3);
  for (vf_uint r = 0; r < p.rows; ++r) {
    vf_uint base[4], nb[5];
    if (!vf_fe_row_bases(offsets.data(), &p, vf_int(r % cy), vf_int(r / cy), base, nb)) continue;
    vf_fe_row_emit(vol, bits.data(), &p, vf_int(r % cy), vf_int(r / cy), base, nb,
                   mesh.positions.data(), mesh.normals.data(), mesh.indices.data());
  }
  return mesh;
}

}  // namespace voxfuse
