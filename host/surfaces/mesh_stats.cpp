// Mesh measures: area, signed enclosed volume (divergence theorem over the triangles) and the
// edge census that tells a closed, consistently oriented two-manifold from anything else.
#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "voxfuse/surfaces.hpp"

namespace voxfuse {

MeshStats mesh_stats(const Mesh& mesh) {
  MeshStats s;
  s.vertices = mesh.vertex_count();
  s.triangles = mesh.triangle_count();
  // Area and volume in double: sum |e1 x e2| / 2 and sum p0 . (p1 x p2) / 6.
  auto P = [&](uint32_t i) {
    return std::array<double, 3>{mesh.positions[3 * i], mesh.positions[3 * i + 1],
                                 mesh.positions[3 * i + 2]};
  };
  // Each directed edge as ((min, max) key, forward?).
  std::vector<std::pair<uint64_t, int>> edges;
  edges.reserve(mesh.indices.size());
  for (size_t t = 0; t < s.triangles; ++t) {
    const uint32_t* v = &mesh.indices[3 * t];
    const auto a = P(v[0]), b = P(v[1]), c = P(v[2]);
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                         u[0] * w[1] - u[1] * w[0]};
    s.area += 0.5 * std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    s.volume += (a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) +
                 a[2] * (b[0] * c[1] - b[1] * c[0])) /
                6.0;
    for (int k = 0; k < 3; ++k) {
      const uint64_t i = v[k], j = v[(k + 1) % 3];
      edges.emplace_back(std::min(i, j) << 32 | std::max(i, j), i < j ? 1 : 0);
    }
  }
  // Census: group equal undirected edges; a good edge is used once each way.
  std::sort(edges.begin(), edges.end());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i, forward = 0;
    while (j < edges.size() && edges[j].first == edges[i].first) forward += edges[j++].second;
    const size_t uses = j - i;
    if (uses == 1)
      ++s.boundary_edges;
    else if (uses > 2)
      ++s.nonmanifold_edges;
    else if (forward != 1)
      ++s.misoriented_edges;
    i = j;
  }
  return s;
}

}  // namespace voxfuse
