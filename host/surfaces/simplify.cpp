// Mesh simplification to a target error (meshoptimizer's edge collapse) and the vertex-sampled
// distance between two meshes that reports how far the simplified surface moved.
#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>

#include "voxfuse/surfaces.hpp"

namespace voxfuse {
namespace {

using V3 = std::array<double, 3>;

V3 sub(const V3& a, const V3& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
double dot(const V3& a, const V3& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
V3 madd(const V3& a, const V3& d, double t) {
  return {a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]};
}

V3 vertex(const Mesh& m, size_t v) {
  return {m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]};
}

// A uniform grid over a mesh's triangles: each cell lists the triangles whose bounding box
// overlaps it. Cell size from the bounding box volume over the triangle count.
class TriangleGrid {
 public:
  explicit TriangleGrid(const Mesh& m) : mesh_(m) {
    const size_t nt = m.triangle_count();
    lo_ = {1e300, 1e300, 1e300};
    V3 hi = {-1e300, -1e300, -1e300};
    for (uint32_t i : m.indices) {
      const V3 p = vertex(m, i);
      for (int a = 0; a < 3; ++a) lo_[a] = std::min(lo_[a], p[a]), hi[a] = std::max(hi[a], p[a]);
    }
    double e[3], vol = 1, emax = 0;
    for (int a = 0; a < 3; ++a) emax = std::max(emax, hi[a] - lo_[a]);
    for (int a = 0; a < 3; ++a) e[a] = std::max(hi[a] - lo_[a], emax * 1e-3 + 1e-9), vol *= e[a];
    h_ = std::cbrt(vol / static_cast<double>(std::max<size_t>(nt, 1)));
    for (int a = 0; a < 3; ++a) {
      h_ = std::max(h_, e[a] / 512);  // at most 512 cells an axis
    }
    for (int a = 0; a < 3; ++a) n_[a] = std::max(1, static_cast<int>(std::ceil(e[a] / h_)));
    // Counting pass, then fill (compressed rows).
    const size_t cells = static_cast<size_t>(n_[0]) * n_[1] * n_[2];
    start_.assign(cells + 1, 0);
    for (int pass = 0; pass < 2; ++pass) {
      std::vector<uint32_t> fill;
      if (pass == 1) {
        for (size_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
        items_.resize(start_[cells]);
        fill.assign(start_.begin(), start_.end() - 1);
      }
      for (size_t t = 0; t < nt; ++t) {
        int c0[3], c1[3];
        for (int a = 0; a < 3; ++a) {
          double mn = 1e300, mx = -1e300;
          for (int k = 0; k < 3; ++k) {
            const double x = m.positions[3 * m.indices[3 * t + k] + a];
            mn = std::min(mn, x), mx = std::max(mx, x);
          }
          c0[a] = cell(mn, a), c1[a] = cell(mx, a);
        }
        for (int z = c0[2]; z <= c1[2]; ++z)
          for (int y = c0[1]; y <= c1[1]; ++y)
            for (int x = c0[0]; x <= c1[0]; ++x) {
              const size_t c = index(x, y, z);
              if (pass == 0)
                ++start_[c + 1];
              else
                items_[fill[c]++] = static_cast<uint32_t>(t);
            }
      }
    }
    stamp_.assign(nt, 0);
  }

  // Distance from p to the nearest triangle: rings of cells around p's cell, stopping once
  // the best distance is no more than the distance to the next unvisited ring.
  double nearest(const V3& p) {
    if (mesh_.triangle_count() == 0) return std::numeric_limits<double>::infinity();
    ++tick_;
    int c[3];
    for (int a = 0; a < 3; ++a) c[a] = cell(p[a], a);
    double best = std::numeric_limits<double>::infinity();
    const int rmax = std::max({n_[0], n_[1], n_[2]});
    for (int r = 0; r <= rmax; ++r) {
      for (int z = c[2] - r; z <= c[2] + r; ++z) {
        if (z < 0 || z >= n_[2]) continue;
        for (int y = c[1] - r; y <= c[1] + r; ++y) {
          if (y < 0 || y >= n_[1]) continue;
          const bool face = std::abs(z - c[2]) == r || std::abs(y - c[1]) == r;
          for (int x = c[0] - r; x <= c[0] + r; x += (face || r == 0) ? 1 : 2 * r) {
            if (x < 0 || x >= n_[0]) continue;
            const size_t ci = index(x, y, z);
            for (size_t k = start_[ci]; k < start_[ci + 1]; ++k) {
              const uint32_t t = items_[k];
              if (stamp_[t] == tick_) continue;
              stamp_[t] = tick_;
              const uint32_t* tri = &mesh_.indices[3 * t];
              best = std::min(
                  best, point_triangle_distance(p, vertex(mesh_, tri[0]), vertex(mesh_, tri[1]),
                                                vertex(mesh_, tri[2])));
            }
          }
        }
      }
      // Any triangle not seen lies only in cells of ring r + 1 or beyond: at least r * h away.
      if (best <= r * h_) break;
    }
    return best;
  }

 private:
  int cell(double x, int a) const {
    const int i = static_cast<int>(std::floor((x - lo_[a]) / h_));
    return std::clamp(i, 0, n_[a] - 1);
  }
  size_t index(int x, int y, int z) const {
    return (static_cast<size_t>(z) * n_[1] + y) * n_[0] + x;
  }

  const Mesh& mesh_;
  V3 lo_;
  double h_ = 1;
  int n_[3] = {1, 1, 1};
  std::vector<size_t> start_;
  std::vector<uint32_t> items_;
  std::vector<uint32_t> stamp_;
  uint32_t tick_ = 0;
};

// Edge collapse can fold a thin part flat into two triangles on the same three vertices,
// back to back (opposite windings), whose edges are then used four times. Such a pair encloses
// nothing: drop both, which leaves the surface around them closed and two-manifold.
void remove_folded_pairs(std::vector<uint32_t>& idx) {
  const size_t nt = idx.size() / 3;
  // Key: the vertices rotated to start at the smallest, so windings compare as sequences.
  std::vector<std::array<uint32_t, 3>> key(nt);
  for (size_t t = 0; t < nt; ++t) {
    const uint32_t* v = &idx[3 * t];
    const int m = v[0] < v[1] ? (v[0] < v[2] ? 0 : 2) : (v[1] < v[2] ? 1 : 2);
    key[t] = {v[m], v[(m + 1) % 3], v[(m + 2) % 3]};
  }
  std::map<std::array<uint32_t, 3>, std::vector<size_t>> open;  // unmatched by reversed key
  std::vector<bool> drop(nt, false);
  for (size_t t = 0; t < nt; ++t) {
    const std::array<uint32_t, 3> rev = {key[t][0], key[t][2], key[t][1]};
    auto it = open.find(rev);
    if (it != open.end() && !it->second.empty()) {
      drop[t] = drop[it->second.back()] = true;
      it->second.pop_back();
    } else {
      open[key[t]].push_back(t);
    }
  }
  size_t w = 0;
  for (size_t t = 0; t < nt; ++t)
    if (!drop[t])
      for (int k = 0; k < 3; ++k) idx[w++] = idx[3 * t + k];
  idx.resize(w);
}

}  // namespace

// Ericson, Real-Time Collision Detection, 5.1.5: the closest point by Voronoi regions.
double point_triangle_distance(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  auto dist = [&](const V3& q) { return std::sqrt(dot(sub(p, q), sub(p, q))); };
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return dist(a);
  const V3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return dist(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return dist(madd(a, ab, d1 / (d1 - d3)));
  const V3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return dist(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return dist(madd(a, ac, d2 / (d2 - d6)));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return dist(madd(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6))));
  const double denom = va + vb + vc;
  if (!(denom > 0)) {  // degenerate triangle: the nearest of its edges
    auto seg = [&](const V3& s, const V3& e) {
      const V3 d = sub(e, s);
      const double len2 = dot(d, d);
      const double t = len2 > 0 ? std::clamp(dot(sub(p, s), d) / len2, 0.0, 1.0) : 0.0;
      return dist(madd(s, d, t));
    };
    return std::min({seg(a, b), seg(b, c), seg(c, a)});
  }
  const double v = vb / denom, w = vc / denom;
  return dist(
      {a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w});
}

double max_vertex_distance(const Mesh& from, const Mesh& to) {
  if (from.vertex_count() == 0) return 0;
  TriangleGrid grid(to);
  double worst = 0;
  for (size_t v = 0; v < from.vertex_count(); ++v)
    worst = std::max(worst, grid.nearest(vertex(from, v)));
  return worst;
}

// Like max_vertex_distance, but over points spread across every triangle of `from`
// (barycentric grid of step 1/4: vertices, edge points and interior points), so a simplified
// mesh whose new triangles cut corners is measured inside the triangles, not only at its
// vertices (which edge collapse takes from the original).
double max_surface_distance(const Mesh& from, const Mesh& to) {
  if (from.triangle_count() == 0) return 0;
  TriangleGrid grid(to);
  constexpr int kSteps = 4;
  double worst = 0;
  for (size_t t = 0; t < from.triangle_count(); ++t) {
    const V3 a = vertex(from, from.indices[3 * t]), b = vertex(from, from.indices[3 * t + 1]),
             c = vertex(from, from.indices[3 * t + 2]);
    for (int i = 0; i <= kSteps; ++i)
      for (int j = 0; i + j <= kSteps; ++j) {
        const double u = double(i) / kSteps, v = double(j) / kSteps, w = 1 - u - v;
        const V3 p = {w * a[0] + u * b[0] + v * c[0], w * a[1] + u * b[1] + v * c[1],
                      w * a[2] + u * b[2] + v * c[2]};
        worst = std::max(worst, grid.nearest(p));
      }
  }
  return worst;
}

Mesh simplify(const Mesh& mesh, double target_error_mm, SimplifyReport* report) {
  Mesh out;
  const bool copy = !(target_error_mm > 0) || mesh.empty();
  if (copy) {
    out = mesh;
  } else {
    const size_t nv = mesh.vertex_count();
    // meshoptimizer's error is relative to this extent (the largest side of the bounding box).
    const float scale = meshopt_simplifyScale(mesh.positions.data(), nv, 3 * sizeof(float));
    const float rel = scale > 0 ? static_cast<float>(target_error_mm / scale) : 0.0f;
    std::vector<uint32_t> idx(mesh.indices.size());
    float result_error = 0;
    // Target count 0: collapse as far as the error allows. Borders locked (there are none in
    // a closed marching-cubes mesh, but an open input keeps its outline).
    const size_t n = meshopt_simplify(idx.data(), mesh.indices.data(), mesh.indices.size(),
                                      mesh.positions.data(), nv, 3 * sizeof(float), 0, rel,
                                      meshopt_SimplifyLockBorder, &result_error);
    idx.resize(n);
    remove_folded_pairs(idx);
    // Keep only the vertices still used, in order of first use; normals follow.
    std::vector<uint32_t> remap(nv, UINT32_MAX);
    const bool normals = mesh.normals.size() == mesh.positions.size();
    for (uint32_t& i : idx) {
      if (remap[i] == UINT32_MAX) {
        remap[i] = static_cast<uint32_t>(out.vertex_count());
        for (int a = 0; a < 3; ++a) {
          out.positions.push_back(mesh.positions[3 * i + a]);
          if (normals) out.normals.push_back(mesh.normals[3 * i + a]);
        }
      }
      i = remap[i];
    }
    out.indices = std::move(idx);
  }
  if (report) {
    report->triangles_before = mesh.triangle_count();
    report->triangles_after = out.triangle_count();
    report->original_to_simplified = copy ? 0 : max_vertex_distance(mesh, out);
    report->simplified_to_original = copy ? 0 : max_surface_distance(out, mesh);
  }
  return out;
}

}  // namespace voxfuse
