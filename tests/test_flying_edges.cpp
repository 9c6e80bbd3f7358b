// Flying-edges marching cubes (kernels/flying_edges.cl, kernels/common/flying_edges.h): the
// device against its scalar reference vertex for vertex on rows that end on and across the
// 32-sample word boundaries, and both against classic cell-by-cell marching cubes
// (marching_cubes_classic), which finds the same surface another way, in another order.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <string>
#include <utility>

#include "surface_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;

namespace {

// Device vs reference: surface_test_util.hpp's declared tolerances. Reference vs classic:
// the same C++ formulas on the host, so positions and normals are equal exactly.
using test::expect_same;
using test::mc;

Grid grid_of(int nx, int ny, int nz) {
  Grid g;
  g.dims = {nx, ny, nz};
  g.spacing = {1, 1, 1};
  g.affine = affine_from_spacing(g.spacing);
  return g;
}

std::vector<float> noise(const Grid& g, int seed) {
  std::vector<float> f(g.voxels());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& v : f) v = u(rng);
  return f;
}

// A noisy blob: inside (>= 0.5) in a ball, with noise near its surface, zero far out, so
// rows hold long empty runs, full runs and every case at the boundary.
std::vector<float> blob(const Grid& g, int seed) {
  std::vector<float> f(g.voxels());
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.3f, 0.3f);
  const double cx = 0.47 * g.dims[0], cy = 0.52 * g.dims[1], cz = 0.49 * g.dims[2];
  const double r = 0.4 * double(std::min({g.dims[0], g.dims[1], g.dims[2]}));
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x) {
        const double d = std::sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz));
        const double base = std::clamp(0.5 - (d - r) / 3.0, 0.0, 1.0);
        f[g.index(x, y, z)] = static_cast<float>(std::clamp(base + u(rng) * (base > 0), 0.0, 1.0));
      }
  return f;
}

using Point = std::array<float, 3>;
using Triangle = std::array<Point, 3>;

Point point(const std::vector<float>& v, size_t i) {
  return {v[3 * i], v[3 * i + 1], v[3 * i + 2]};
}

// The mesh as a sorted list of triangles by vertex position, each rotated so that its
// smallest corner comes first (the winding kept), and its sorted (position, normal) pairs
// (two edges may cross at the same sample, where a value equals iso: no map by position).
std::vector<Triangle> triangles_of(const Mesh& m, std::vector<std::pair<Point, Point>>* vertices) {
  std::vector<Triangle> t(m.triangle_count());
  for (size_t k = 0; k < t.size(); ++k) {
    Triangle tri;
    for (int c = 0; c < 3; ++c) tri[c] = point(m.positions, m.indices[3 * k + c]);
    std::rotate(tri.begin(), std::min_element(tri.begin(), tri.end()), tri.end());
    t[k] = tri;
  }
  std::sort(t.begin(), t.end());
  for (size_t v = 0; v < m.vertex_count(); ++v)
    vertices->push_back({point(m.positions, v), point(m.normals, v)});
  std::sort(vertices->begin(), vertices->end());
  return t;
}

// Reference and classic: the same vertices with the same normals, the same triangles with
// the same winding, whatever the order.
void expect_same_surface(const Mesh& fe, const Mesh& classic) {
  ASSERT_EQ(fe.vertex_count(), classic.vertex_count());
  ASSERT_EQ(fe.triangle_count(), classic.triangle_count());
  std::vector<std::pair<Point, Point>> vf, vc;
  const auto a = triangles_of(fe, &vf), b = triangles_of(classic, &vc);
  EXPECT_TRUE(vf == vc) << "the vertices or their normals differ";
  EXPECT_TRUE(a == b) << "the triangle sets differ";
}

}  // namespace

// Row lengths around the 32-sample words of the inside bits (the padded row holds nx + 2
// samples): one word exactly, one sample over, several words, and a single column.
TEST(FlyingEdges, DeviceMatchesReferenceAcrossWordBoundaries) {
  for (int nx : {1, 2, 29, 30, 31, 32, 33, 62, 63, 95, 130}) {
    SCOPED_TRACE("nx " + std::to_string(nx));
    const Grid g = grid_of(nx, 7, 5);
    const auto f = noise(g, nx);
    const Mesh ref = marching_cubes_reference(g, f);
    EXPECT_GT(ref.triangle_count(), size_t(nx) * 4);
    expect_same(mc().extract(g, f), ref);
    EXPECT_TRUE(mesh_stats(ref).closed_manifold());
  }
}

TEST(FlyingEdges, SameSurfaceAsClassicMarchingCubes) {
  // Noise (every case, ambiguous faces included), a noisy blob with long empty and full runs,
  // and the phantom's tissues on an anisotropic grid.
  for (int seed : {1, 2}) {
    SCOPED_TRACE("noise seed " + std::to_string(seed));
    const Grid g = grid_of(37, 11, 9);
    const auto f = noise(g, seed);
    expect_same_surface(marching_cubes_reference(g, f), marching_cubes_classic(g, f));
  }
  {
    SCOPED_TRACE("blob");
    const Grid g = grid_of(70, 45, 33);
    const auto f = blob(g, 3);
    const Mesh fe = marching_cubes_reference(g, f);
    EXPECT_GT(fe.triangle_count(), 5000u);
    expect_same_surface(fe, marching_cubes_classic(g, f));
    expect_same(mc().extract(g, f), fe);
  }
  const Phantom ph = test::small_phantom();
  for (int t = 1; t < kPhantomTissues; ++t) {
    SCOPED_TRACE(phantom_tissue_name(t));
    const auto f = ph.fractions[t].to_float();
    expect_same_surface(marching_cubes_reference(ph.study.grid, f),
                        marching_cubes_classic(ph.study.grid, f));
  }
}

TEST(FlyingEdges, MirroredAffineWindsLikeClassic) {
  Grid g = grid_of(34, 20, 18);
  g.affine = {-0.65, 0, 0, 20, 0, 0.65, 0, -15, 0, 0, 0.8, 3, 0, 0, 0, 1};
  const auto f = blob(g, 5);
  const Mesh fe = marching_cubes_reference(g, f);
  expect_same_surface(fe, marching_cubes_classic(g, f));
  EXPECT_GT(mesh_stats(fe).volume, 0) << "wound inward";
  expect_same(mc().extract(g, f), fe);
}

// The documented order: rows in (y, z) order, and in each row its x-edge vertices, then its
// y-edge, then its z-edge vertices, each in x order. With an identity affine a vertex on an
// x-edge has integer y and z (shifted by the padding: cell row (Y, Z) holds y = Y - 1,
// z = Z - 1) and a fractional x, and so on.
TEST(FlyingEdges, VerticesComeRowByRowThenAxisThenX) {
  const Grid g = grid_of(40, 9, 7);
  auto f = noise(g, 9);
  // Values at least 0.05 from iso, so no crossing rounds onto a sample.
  for (float& v : f) v = v < 0.5f ? 0.02f + 0.86f * v : 0.55f + 0.86f * (v - 0.5f);
  const Mesh m = mc().extract(g, f);
  ASSERT_GT(m.vertex_count(), 1000u);
  std::array<double, 4> last = {-1, -1, -1, -1};  // (row, axis, x, -)
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    const Point p = point(m.positions, v);
    int axis = -1;
    for (int a = 0; a < 3; ++a)
      if (p[a] != std::floor(p[a])) axis = a;
    ASSERT_GE(axis, 0) << "vertex " << v << " is not on an edge";
    // The owning cell's lower sample along the edge axis.
    const double y = axis == 1 ? std::floor(p[1]) : p[1], z = axis == 2 ? std::floor(p[2]) : p[2];
    const std::array<double, 4> key = {(z + 1) * (g.dims[1] + 1) + (y + 1), double(axis), p[0], 0};
    ASSERT_TRUE(last < key) << "vertex " << v << " out of order";
    last = key;
  }
}
