// Marching cubes (kernels/flying_edges.cl) against its scalar reference and analytic truth:
// spheres, tori and the phantom give closed, outward, accurate meshes; edge cases do not crash.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/test_hooks.hpp"
#include "surface_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;

namespace {

using test::expect_same;
using test::mc;

// Device vs reference: surface_test_util.hpp's declared tolerances. Against analytic truth: area
// and enclosed volume within 1%, vertices within 0.1 voxel of the surface for a smooth probability
// (a ramp of the signed distance, as a classifier's posterior is smooth). Box-filtered
// partial-volume fractions (the phantom's) are not linear across the boundary, so linear
// interpolation errs by up to ~0.11 voxel there (measured 0.106 on the sphere): those are held to
// 0.15 voxel.
constexpr double kAreaRel = 0.01, kVolumeRel = 0.01, kVertexVoxels = 0.1;
constexpr double kFractionVertexVoxels = 0.15;
constexpr double kPi = 3.14159265358979323846;

Grid cube_grid(int n, double spacing = 1.0) {
  Grid g;
  g.dims = {n, n, n};
  g.spacing = {spacing, spacing, spacing};
  g.affine = affine_from_spacing(g.spacing);
  return g;
}

// The largest |signed distance| of a vertex (mm), and the smallest cosine between a vertex
// normal and the analytic outward normal (the sdf's gradient by central differences).
void surface_errors(const Mesh& m, const SignedDistance& sdf, double* max_dist, double* min_cos) {
  *max_dist = 0;
  *min_cos = 1;
  const double h = 1e-4;
  for (size_t v = 0; v < m.vertex_count(); ++v) {
    std::array<double, 3> p = {m.positions[3 * v], m.positions[3 * v + 1], m.positions[3 * v + 2]};
    *max_dist = std::max(*max_dist, std::fabs(sdf(p)));
    double g[3], len = 0, dot = 0;
    for (int a = 0; a < 3; ++a) {
      auto q = p, r = p;
      q[a] += h;
      r[a] -= h;
      g[a] = (sdf(q) - sdf(r)) / (2 * h);
      len += g[a] * g[a];
    }
    for (int a = 0; a < 3; ++a) dot += g[a] / std::sqrt(len) * m.normals[3 * v + a];
    *min_cos = std::min(*min_cos, dot);
  }
}

// A smooth probability whose 0.5 level set is the shape: a linear ramp of the signed
// distance over two voxels (voxel_mm: the smallest spacing).
std::vector<float> ramp(const Grid& g, const SignedDistance& sdf, double voxel_mm) {
  std::vector<float> f(g.voxels());
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x) {
        const double d = sdf(g.world(double(x), double(y), double(z)));
        f[g.index(x, y, z)] = static_cast<float>(std::clamp(0.5 - d / (2 * voxel_mm), 0.0, 1.0));
      }
  return f;
}

// The checks every analytic shape must pass, on the device mesh, with the reference equal:
// first with the smooth probability, then with partial-volume fractions.
void check_shape(const Grid& g, const SignedDistance& sdf, double area, double volume,
                 double voxel_mm) {
  for (bool fractions : {false, true}) {
    SCOPED_TRACE(fractions ? "partial-volume fractions" : "smooth probability");
    const auto f = fractions ? implicit_fractions(g, sdf, 6) : ramp(g, sdf, voxel_mm);
    const Mesh dev = mc().extract(g, f);
    expect_same(dev, marching_cubes_reference(g, f));
    const MeshStats s = mesh_stats(dev);
    EXPECT_TRUE(s.closed_manifold()) << s.boundary_edges << " boundary, " << s.nonmanifold_edges
                                     << " non-manifold, " << s.misoriented_edges << " misoriented";
    EXPECT_NEAR(s.area, area, kAreaRel * area);
    EXPECT_GT(s.volume, 0) << "wound inward";
    EXPECT_NEAR(s.volume, volume, kVolumeRel * volume);
    double max_dist, min_cos;
    surface_errors(dev, sdf, &max_dist, &min_cos);
    ::testing::Test::RecordProperty(
        fractions ? "max_vertex_error_fractions_mm" : "max_vertex_error_smooth_mm",
        std::to_string(max_dist));
    std::printf("  %s: %zu triangles, area %+.3f%%, volume %+.3f%%, max vertex error %.4f voxel\n",
                fractions ? "fractions" : "smooth", s.triangles, 100 * (s.area / area - 1),
                100 * (s.volume / volume - 1), max_dist / voxel_mm);
    EXPECT_LT(max_dist, (fractions ? kFractionVertexVoxels : kVertexVoxels) * voxel_mm)
        << "a vertex is off the analytic surface";
    EXPECT_GT(min_cos, 0.9) << "a normal points away from the analytic outward normal";
  }
}

}  // namespace

TEST(Surfaces, SphereIsClosedAccurateAndOutward) {
  const double R = 15.5;
  check_shape(cube_grid(40), sphere_distance({19.3, 20.1, 18.7}, R), 4 * kPi * R * R,
              4.0 / 3.0 * kPi * R * R * R, 1.0);
}

TEST(Surfaces, TorusIsClosedAccurateAndOutward) {
  Grid g = cube_grid(48);
  g.dims[2] = 24;
  const double R = 14, r = 6;
  check_shape(g, torus_distance({23.6, 23.2, 11.4}, R, r), 4 * kPi * kPi * R * r,
              2 * kPi * kPi * R * r * r, 1.0);
}

TEST(Surfaces, MirroredAnisotropicAffineKeepsOutwardOrientation) {
  // A mirrored x axis, anisotropic spacing like the phantom, an offset origin.
  Grid g;
  g.dims = {56, 52, 44};
  g.spacing = {0.65, 0.65, 0.8};
  g.affine = {-0.65, 0, 0, 20, 0, 0.65, 0, -15, 0, 0, 0.8, 3, 0, 0, 0, 1};
  const auto c = g.world(27.4, 25.6, 21.2);
  const double R = 13;
  check_shape(g, sphere_distance(c, R), 4 * kPi * R * R, 4.0 / 3.0 * kPi * R * R * R, 0.65);
}

TEST(Surfaces, RotatedAffineKeepsOutwardOrientation) {
  // A rotation about z by 30 degrees and a mirrored y: normals go through inverse(A)^T.
  Grid g = cube_grid(36);
  const double cs = std::cos(kPi / 6), sn = std::sin(kPi / 6);
  g.affine = {cs, sn, 0, 0, sn, -cs, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const double R = 12;
  check_shape(g, sphere_distance(g.world(17.5, 17.2, 17.9), R), 4 * kPi * R * R,
              4.0 / 3.0 * kPi * R * R * R, 1.0);
}

TEST(Surfaces, RandomFieldGivesClosedManifoldMatchingReference) {
  // Noise visits every case, ambiguous faces included: the tables must still close up.
  for (int seed : {1, 2, 3}) {
    Grid g = cube_grid(13);
    g.dims = {13, 11, 9};
    std::vector<float> f(g.voxels());
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0, 1);
    for (auto& v : f) v = u(rng);
    const Mesh dev = mc().extract(g, f);
    SCOPED_TRACE("seed " + std::to_string(seed));
    expect_same(dev, marching_cubes_reference(g, f));
    const MeshStats s = mesh_stats(dev);
    EXPECT_GT(s.triangles, 500u);
    EXPECT_TRUE(s.closed_manifold()) << s.boundary_edges << " boundary, " << s.nonmanifold_edges
                                     << " non-manifold, " << s.misoriented_edges << " misoriented";
    EXPECT_GT(s.volume, 0);
  }
}

TEST(Surfaces, TriangleCountIsDeterministic) {
  const Grid g = cube_grid(32);
  const auto f = implicit_fractions(g, torus_distance({15.5, 16, 15.7}, 9, 4), 4);
  const Mesh a = mc().extract(g, f), b = mc().extract(g, f);
  EXPECT_EQ(a.indices, b.indices);
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.triangle_count(), marching_cubes_reference(g, f).triangle_count());
}

TEST(Surfaces, EmptyMaterialGivesEmptyMesh) {
  const Grid g = cube_grid(9);
  const std::vector<float> zero(g.voxels(), 0.0f);
  EXPECT_TRUE(mc().extract(g, zero).empty());
  EXPECT_EQ(mc().extract(g, zero).vertex_count(), 0u);
  EXPECT_TRUE(marching_cubes_reference(g, zero).empty());
}

TEST(Surfaces, FullVolumeAndSingleVoxelAreClosedAtTheBorder) {
  // Material up to the border is closed by the padding: the box of voxel centres grown by
  // half a voxel (the crossing of 1 -> 0 at iso 0.5), and a single voxel's octahedron.
  const Grid g = cube_grid(6, 2.0);
  const Mesh box = mc().extract(g, std::vector<float>(g.voxels(), 1.0f));
  const MeshStats s = mesh_stats(box);
  EXPECT_TRUE(s.closed_manifold());
  EXPECT_NEAR(s.volume, std::pow(6 * 2.0, 3), 0.1 * std::pow(12.0, 3));
  const Mesh one = mc().extract(cube_grid(1), std::vector<float>{1.0f});
  EXPECT_EQ(one.triangle_count(), 8u);
  EXPECT_TRUE(mesh_stats(one).closed_manifold());
  EXPECT_NEAR(mesh_stats(one).volume, 4.0 / 3.0 * 0.125, 1e-6);  // octahedron, radius 0.5
}

TEST(Surfaces, IsoValueMovesTheSurface) {
  const Grid g = cube_grid(28);
  const auto f = implicit_fractions(g, sphere_distance({13.6, 13.4, 13.5}, 9), 4);
  SurfaceOptions lo, hi;
  lo.iso = 0.2f;
  hi.iso = 0.8f;
  EXPECT_GT(mesh_stats(mc().extract(g, f, lo)).volume, mesh_stats(mc().extract(g, f)).volume);
  EXPECT_LT(mesh_stats(mc().extract(g, f, hi)).volume, mesh_stats(mc().extract(g, f)).volume);
  expect_same(mc().extract(g, f, lo), marching_cubes_reference(g, f, lo));
}

TEST(Surfaces, PhantomTissuesGiveClosedMeshesMatchingReference) {
  const Phantom ph = test::small_phantom();
  for (int t = 1; t < kPhantomTissues; ++t) {
    SCOPED_TRACE(phantom_tissue_name(t));
    const auto f = ph.fractions[t].to_float();
    const Mesh dev = mc().extract(ph.study.grid, f);
    expect_same(dev, marching_cubes_reference(ph.study.grid, f));
    const MeshStats s = mesh_stats(dev);
    EXPECT_GT(s.triangles, 100u);
    EXPECT_TRUE(s.closed_manifold());
    EXPECT_GT(s.volume, 0);
  }
}

TEST(Surfaces, BadInputIsAnErrorNotACrash) {
  const Grid g = cube_grid(4);
  EXPECT_THROW(mc().extract(g, std::vector<float>(10)), Error);
  EXPECT_THROW(marching_cubes_reference(g, std::vector<float>(10)), Error);
  SurfaceOptions nan;
  nan.iso = std::nanf("");
  EXPECT_THROW(mc().extract(g, std::vector<float>(64), nan), Error);
  Grid singular = g;
  singular.affine[0] = 0;
  EXPECT_THROW(mc().extract(singular, std::vector<float>(64)), Error);
  Grid empty = g;
  empty.dims = {0, 4, 4};
  EXPECT_THROW(marching_cubes_reference(empty, {}), Error);
}

// A small phantom whose fractions are written as a classification would write them (prob_<k>).
static Phantom write_phantom_probabilities(const std::string& probs) {
  const Phantom ph = test::small_phantom();
  std::filesystem::create_directories(probs);
  for (int t = 0; t < kPhantomTissues; ++t)
    write_nifti(probs + "/prob_" + std::to_string(t) + ".nii.gz", ph.fractions[t]);
  return ph;
}

TEST(Surfaces, CommandWritesClosedMeshesPerMaterialAndFailsInOneLine) {
  // The phantom's fractions as a classification would write them (prob_<k>), then the CLI.
  const std::string dir = test::scratch_dir();
  const Phantom ph = write_phantom_probabilities(dir + "/probs");
  const std::string cli = std::string(VOXFUSE_CLI) + " -q surfaces ";
  ASSERT_EQ(std::system((cli + dir + "/probs --skip 0 --out " + dir + "/meshes > " + dir +
                         "/report.txt 2>&1")
                            .c_str()),
            0);
  for (int k = 1; k < kPhantomTissues; ++k) {
    const Mesh m = read_ply(dir + "/meshes/" + std::to_string(k) + ".ply");
    const Mesh ref = marching_cubes_reference(ph.study.grid, ph.fractions[k].to_float());
    EXPECT_EQ(m.indices, ref.indices) << "class " << k;
    EXPECT_TRUE(mesh_stats(m).closed_manifold()) << "class " << k;
  }
  // PLY only by default; --formats adds the OBJ + MTL and the glTF binary.
  EXPECT_FALSE(std::filesystem::exists(dir + "/meshes/surfaces.obj"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/meshes/surfaces.glb"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/meshes/0.ply"));  // skipped
  ASSERT_EQ(std::system((cli + dir + "/probs --skip 0 --formats ply,obj,gltf --out " + dir +
                         "/all > /dev/null 2>&1")
                            .c_str()),
            0);
  for (const char* f : {"1.ply", "surfaces.obj", "surfaces.mtl", "surfaces.glb"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/all/" + f)) << f;
  ASSERT_EQ(std::system(
                (cli + dir + "/probs --skip 0 --formats obj --out " + dir + "/obj > /dev/null 2>&1")
                    .c_str()),
            0);
  EXPECT_TRUE(std::filesystem::exists(dir + "/obj/surfaces.obj"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/obj/1.ply"));
  // An unknown format: exit status 1 and one line naming it.
  EXPECT_NE(std::system((cli + dir + "/probs --formats stl --out " + dir + "/stl > " + dir +
                         "/fmt.txt 2>&1")
                            .c_str()),
            0);
  std::ifstream fmt(dir + "/fmt.txt");
  std::string fline, frest;
  std::getline(fmt, fline);
  EXPECT_NE(fline.find("stl"), std::string::npos) << fline;
  EXPECT_FALSE(std::getline(fmt, frest)) << "more than one line: " << frest;
  // A folder without probabilities: exit status 1 and one line naming it.
  std::filesystem::create_directories(dir + "/none");
  EXPECT_NE(std::system((cli + dir + "/none > " + dir + "/err.txt 2>&1").c_str()), 0);
  std::ifstream err(dir + "/err.txt");
  std::string line, rest;
  std::getline(err, line);
  EXPECT_NE(line.find("no prob_<k>.nii[.gz] or fraction_<tissue>.nii[.gz] files"),
            std::string::npos)
      << line;
  EXPECT_FALSE(std::getline(err, rest)) << "more than one line: " << rest;
}

// --- Simplification (host/surfaces/simplify.cpp) ---

// The brute force the grid-accelerated max_vertex_distance must equal: every vertex of
// `from` against every triangle of `to`.
static double brute_max_distance(const Mesh& from, const Mesh& to) {
  auto v = [](const Mesh& m, size_t i) {
    return std::array<double, 3>{m.positions[3 * i], m.positions[3 * i + 1],
                                 m.positions[3 * i + 2]};
  };
  double worst = 0;
  for (size_t p = 0; p < from.vertex_count(); ++p) {
    double best = 1e300;
    for (size_t t = 0; t < to.triangle_count(); ++t)
      best = std::min(best, point_triangle_distance(v(from, p), v(to, to.indices[3 * t]),
                                                    v(to, to.indices[3 * t + 1]),
                                                    v(to, to.indices[3 * t + 2])));
    worst = std::max(worst, best);
  }
  return worst;
}

// The same over points spread across every triangle of `from` (barycentric step 1/4), the
// brute force of the simplified-to-original direction.
static double brute_max_surface_distance(const Mesh& from, const Mesh& to) {
  auto v = [](const Mesh& m, size_t i) {
    return std::array<double, 3>{m.positions[3 * i], m.positions[3 * i + 1],
                                 m.positions[3 * i + 2]};
  };
  double worst = 0;
  for (size_t f = 0; f < from.triangle_count(); ++f)
    for (int i = 0; i <= 4; ++i)
      for (int j = 0; i + j <= 4; ++j) {
        const double u = i / 4.0, w = j / 4.0, r = 1 - u - w;
        const auto a = v(from, from.indices[3 * f]), b = v(from, from.indices[3 * f + 1]),
                   c = v(from, from.indices[3 * f + 2]);
        const std::array<double, 3> p = {r * a[0] + u * b[0] + w * c[0],
                                         r * a[1] + u * b[1] + w * c[1],
                                         r * a[2] + u * b[2] + w * c[2]};
        double best = 1e300;
        for (size_t t = 0; t < to.triangle_count(); ++t)
          best = std::min(best, point_triangle_distance(p, v(to, to.indices[3 * t]),
                                                        v(to, to.indices[3 * t + 1]),
                                                        v(to, to.indices[3 * t + 2])));
        worst = std::max(worst, best);
      }
  return worst;
}

TEST(SurfacesSimplify, PointTriangleDistanceRegions) {
  const std::array<double, 3> a = {0, 0, 0}, b = {2, 0, 0}, c = {0, 2, 0};
  EXPECT_NEAR(point_triangle_distance({0.5, 0.5, 3}, a, b, c), 3, 1e-12);            // face
  EXPECT_NEAR(point_triangle_distance({-3, -4, 0}, a, b, c), 5, 1e-12);              // vertex a
  EXPECT_NEAR(point_triangle_distance({1, -1, 1}, a, b, c), std::sqrt(2.0), 1e-12);  // edge ab
  EXPECT_NEAR(point_triangle_distance({2, 2, 0}, a, b, c), std::sqrt(2.0), 1e-12);   // edge bc
  EXPECT_NEAR(point_triangle_distance({1, 1, 0}, a, b, c), 0, 1e-12);                // on edge bc
}

TEST(SurfacesSimplify, SphereStaysClosedWithFewerTrianglesWithinTheError) {
  const Grid g = cube_grid(40);  // 1 mm voxels
  const double R = 15, target = 0.2;
  const Mesh m = marching_cubes_reference(g, ramp(g, sphere_distance({19.3, 20.1, 18.7}, R), 1));
  SimplifyReport r;
  const Mesh s = simplify(m, target, &r);
  const MeshStats st = mesh_stats(s);
  EXPECT_TRUE(st.closed_manifold()) << st.boundary_edges << " boundary, " << st.nonmanifold_edges
                                    << " non-manifold, " << st.misoriented_edges << " misoriented";
  EXPECT_EQ(r.triangles_before, m.triangle_count());
  EXPECT_EQ(r.triangles_after, s.triangle_count());
  std::printf("sphere R %g: %zu -> %zu triangles, distances %.4f / %.4f mm (target %g)\n", R,
              r.triangles_before, r.triangles_after, r.original_to_simplified,
              r.simplified_to_original, target);
  EXPECT_LT(s.triangle_count() * 4, m.triangle_count());  // far fewer
  EXPECT_LE(r.max_distance(), 2.5 * target);              // measured 0.347 mm (1.7x)
  EXPECT_GT(r.max_distance(), 0);
  // Compacted: every vertex used, normals kept unit.
  EXPECT_EQ(s.normals.size(), s.positions.size());
  std::vector<bool> used(s.vertex_count(), false);
  for (uint32_t i : s.indices) used.at(i) = true;
  EXPECT_TRUE(std::all_of(used.begin(), used.end(), [](bool u) { return u; }));
  // Chords cut inside the convex sphere: measured 2.1% less volume.
  EXPECT_NEAR(st.volume, mesh_stats(m).volume, 0.03 * mesh_stats(m).volume);
}

TEST(SurfacesSimplify, ReportedDistanceMatchesBruteForce) {
  const Grid g = cube_grid(16);
  const Mesh m = marching_cubes_reference(g, ramp(g, sphere_distance({7.6, 7.3, 8.1}, 5), 1));
  for (double target : {0.1, 0.3}) {
    SimplifyReport r;
    const Mesh s = simplify(m, target, &r);
    ASSERT_LT(s.triangle_count(), m.triangle_count());
    EXPECT_NEAR(r.original_to_simplified, brute_max_distance(m, s), 1e-12) << target;
    EXPECT_NEAR(r.simplified_to_original, brute_max_surface_distance(s, m), 1e-12) << target;
    EXPECT_GT(r.simplified_to_original, 0) << "new triangles cut inside the sphere";
  }
}

TEST(SurfacesSimplify, ZeroErrorKeepsTheMeshAndEmptyStaysEmpty) {
  const Grid g = cube_grid(16);
  const Mesh m = marching_cubes_reference(g, ramp(g, sphere_distance({7.6, 7.3, 8.1}, 5), 1));
  SimplifyReport r;
  const Mesh s = simplify(m, 0, &r);
  EXPECT_EQ(s.triangle_count(), m.triangle_count());
  EXPECT_EQ(s.indices, m.indices);
  EXPECT_EQ(r.triangles_after, r.triangles_before);
  EXPECT_EQ(r.max_distance(), 0);
  const Mesh e = simplify(Mesh{}, 0.5, &r);
  EXPECT_TRUE(e.empty());
  EXPECT_EQ(e.vertex_count(), 0u);
  EXPECT_EQ(r.triangles_before, 0u);
  EXPECT_EQ(r.triangles_after, 0u);
}

TEST(SurfacesSimplify, CommandWritesSimplifiedMeshesAndReportsThem) {
  const std::string dir = test::scratch_dir();
  const Phantom ph = write_phantom_probabilities(dir + "/probs");
  const std::string cli = std::string(VOXFUSE_CLI) + " -q surfaces ";
  ASSERT_EQ(std::system((cli + dir + "/probs --skip 0 --formats ply --simplify 0.5 --out " + dir +
                         "/meshes > " + dir + "/report.txt 2>&1")
                            .c_str()),
            0);
  std::ifstream in(dir + "/report.txt");
  const std::string report((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(report.find("simplified to a target error of 0.5 mm"), std::string::npos) << report;
  for (int k = 1; k < kPhantomTissues; ++k) {
    const Mesh m = read_ply(dir + "/meshes/" + std::to_string(k) + ".ply");
    const Mesh ref = marching_cubes_reference(ph.study.grid, ph.fractions[k].to_float());
    EXPECT_LT(m.triangle_count(), ref.triangle_count()) << "class " << k;
    EXPECT_NE(report.find(std::to_string(ref.triangle_count())), std::string::npos) << k;
    EXPECT_NE(report.find(std::to_string(m.triangle_count())), std::string::npos) << k;
  }
  EXPECT_NE(std::system((cli + dir + "/probs --simplify -1 > /dev/null 2>&1").c_str()), 0);
}

// Device faults (injected): the row kernels (groups of 64) retry smaller and give the same
// mesh; the row scan needs its compiled group of 256 and fails with a clear error.
TEST(DeviceFaults, RefusedGroupsRetryOrFailClearly) {
  const Grid g = cube_grid(20);
  const auto f = ramp(g, sphere_distance({9.3, 10.1, 9.7}, 6), 1);
  const Mesh want = marching_cubes_reference(g, f);
  // Launches above 32 items fail twice: fe_bits and fe_counts once each, which rerun with
  // groups of 32; the scan and fe_emit are not touched.
  inject_launch_faults(2, 32, CL_OUT_OF_RESOURCES);
  const Mesh dev = mc().extract(g, f);
  EXPECT_EQ(injected_launch_faults(), 2);
  expect_same(dev, want);
  // Everything above 128 items fails: the row kernels run as they are, then mc_scan_rows
  // (compiled for 256) stops with a clear error.
  inject_launch_faults(1000, 128, CL_INVALID_WORK_GROUP_SIZE);
  const std::string m = test::error_of([&] { mc().extract(g, f); });
  const int faults = injected_launch_faults();
  inject_launch_faults(0, 0, 0);
  EXPECT_GE(faults, 1);
  EXPECT_NE(m.find("kernel mc_scan_rows"), std::string::npos) << m;
  EXPECT_NE(m.find("refused the work group of 256 items that the kernel needs"), std::string::npos)
      << m;
  EXPECT_NE(m.find("CL_INVALID_WORK_GROUP_SIZE"), std::string::npos) << m;
}

TEST(DeviceFaults, VolumeLargerThanTheDeviceIsRefusedWithSizes) {
  const Grid g = cube_grid(20);
  const auto f = ramp(g, sphere_distance({9.3, 10.1, 9.7}, 6), 1);
  // A Device of its own: the one mc() shares keeps its real limits.
  auto d = Device::open();
  limit_memory(*d, 0, 20000);  // pretend 20000 bytes of global memory
  MarchingCubes small(d);
  const std::string msg = test::error_of([&] { small.extract(g, f); });
  EXPECT_NE(msg.find("surfaces: needs"), std::string::npos) << msg;
  EXPECT_NE(msg.find("bytes of device memory in 4 buffers"), std::string::npos) << msg;
  EXPECT_NE(msg.find("has 20000 bytes"), std::string::npos) << msg;
}

// Non-finite values count as outside (a warning counts them): no NaN vertex or normal, and
// the mesh is the one with those voxels set below iso.
TEST(BadInput, NonFiniteValuesAreOutsideWithoutNanVertices) {
  const Grid g = cube_grid(20);
  auto f = ramp(g, sphere_distance({9.3, 10.1, 9.7}, 6), 1);
  auto low = f;
  size_t k = 0;
  for (size_t i = 0; i < f.size(); i += 29, ++k) {
    f[i] = k % 3 == 0 ? NAN : k % 3 == 1 ? INFINITY : -INFINITY;
    low[i] = std::nextafter(0.0f, -1.0f);  // below the ramp's minimum (0) and iso
  }
  const Mesh m = mc().extract(g, f);
  ASSERT_GT(m.triangle_count(), 0u);
  for (float v : m.positions) ASSERT_TRUE(std::isfinite(v));
  for (float v : m.normals) ASSERT_TRUE(std::isfinite(v));
  expect_same(m, mc().extract(g, low));
}

// No half-written output after an error: the second mesh write fails (injected after its
// temporary was written); surfaces exits non-zero and leaves only the first mesh, complete.
TEST(SurfacesCli, FailedWriteLeavesNoPartialFile) {
  const std::string dir = test::scratch_dir();
  write_phantom_probabilities(dir + "/probs");
  const std::string cmd = "VOXFUSE_FAULT_WRITE=2 " + std::string(VOXFUSE_CLI) + " -q surfaces " +
                          dir + "/probs --skip 0 --formats ply --out " + dir + "/meshes";
  EXPECT_NE(test::run(cmd + " > /dev/null 2>&1"), 0);
  EXPECT_EQ(test::leftover_temporaries(dir + "/meshes"), std::vector<std::string>{});
  int meshes = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/meshes")) {
    EXPECT_GT(read_ply(e.path().string()).triangle_count(), 0u) << e.path();
    ++meshes;
  }
  EXPECT_EQ(meshes, 1);
}
