// The ray caster's iso-surface mode (Fusion::Iso): device against the scalar reference,
// analytic depth order and compositing, empty-space skipping, and agreement of its
// silhouettes with a rasterisation of the marching-cubes meshes from the same camera.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "common/raycast_shared.h"
#include "render/raycast/raycast_setup.hpp"
#include "render_test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/surfaces.hpp"

using namespace voxfuse;
using voxfuse::test::expect_close;
using voxfuse::test::grid_of;
using voxfuse::test::small_view;

namespace {

// Smooth ball: p = 0.5 + 0.5 tanh((R - r) / w), r in voxels from c.
float ball(double x, double y, double z, std::array<double, 3> c, double R, double w = 1.5) {
  const double r = std::sqrt(std::pow(x - c[0], 2) + std::pow(y - c[1], 2) + std::pow(z - c[2], 2));
  return float(0.5 + 0.5 * std::tanh((R - r) / w));
}

// K overlapping balls of different radii on an anisotropic, rotated grid.
struct Scene {
  Grid grid;
  std::vector<float> planar;
  int K;
};
Scene balls_scene(int K) {
  Scene s{grid_of({26, 22, 18}, {0.9, 1.1, 1.4}), {}, K};
  const double c = std::cos(0.3), sn = std::sin(0.3);
  s.grid.affine = {0.9 * c, -1.1 * sn, 0, -4, 0.9 * sn, 1.1 * c, 0, 2, 0, 0, 1.4, 1, 0, 0, 0, 1};
  s.planar.resize(s.grid.voxels() * K);
  for (int k = 0; k < K; ++k)
    for (int z = 0; z < 18; ++z)
      for (int y = 0; y < 22; ++y)
        for (int x = 0; x < 26; ++x)
          s.planar[k * s.grid.voxels() + s.grid.index(x, y, z)] =
              ball(x, y, z, {8 + 4.5 * k, 9 + 1.5 * k, 8.5}, 6.5 - 1.5 * k);
  return s;
}

// Pixel centres covered by the projection of any triangle of the meshes (the silhouette of
// the meshes seen by the render's camera), as a W x H mask.
std::vector<uint8_t> rasterise(const std::vector<Mesh>& meshes, const RaycastParams& p) {
  const int W = p.width, H = p.height;
  std::vector<uint8_t> mask(size_t(W) * H, 0);
  const double e[3] = {p.eye[0], p.eye[1], p.eye[2]},
               f[3] = {p.forward[0], p.forward[1], p.forward[2]};
  const double R[3] = {p.right[0], p.right[1], p.right[2]}, U[3] = {p.up[0], p.up[1], p.up[2]};
  const double rr = R[0] * R[0] + R[1] * R[1] + R[2] * R[2],
               uu = U[0] * U[0] + U[1] * U[1] + U[2] * U[2];
  for (const Mesh& m : meshes) {
    // Vertex -> continuous pixel coordinates (pixel centres at integers).
    std::vector<double> xy(m.vertex_count() * 2);
    for (size_t v = 0; v < m.vertex_count(); ++v) {
      const double d[3] = {m.positions[3 * v] - e[0], m.positions[3 * v + 1] - e[1],
                           m.positions[3 * v + 2] - e[2]};
      const double s = p.ortho ? 1.0 : d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
      const double u = (d[0] * R[0] + d[1] * R[1] + d[2] * R[2]) / (rr * s);
      const double w = (d[0] * U[0] + d[1] * U[1] + d[2] * U[2]) / (uu * s);
      xy[2 * v] = (u + 1) * W / 2 - 0.5;
      xy[2 * v + 1] = (1 - w) * H / 2 - 0.5;
    }
    for (size_t t = 0; t < m.triangle_count(); ++t) {
      const double* a = &xy[2 * m.indices[3 * t]];
      const double* b = &xy[2 * m.indices[3 * t + 1]];
      const double* c = &xy[2 * m.indices[3 * t + 2]];
      const double area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
      if (area == 0) continue;
      const int x0 = std::max(0, int(std::ceil(std::min({a[0], b[0], c[0]}))));
      const int x1 = std::min(W - 1, int(std::floor(std::max({a[0], b[0], c[0]}))));
      const int y0 = std::max(0, int(std::ceil(std::min({a[1], b[1], c[1]}))));
      const int y1 = std::min(H - 1, int(std::floor(std::max({a[1], b[1], c[1]}))));
      const double sg = area > 0 ? 1 : -1;
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double e0 = sg * ((b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]));
          const double e1 = sg * ((c[0] - b[0]) * (y - b[1]) - (c[1] - b[1]) * (x - b[0]));
          const double e2 = sg * ((a[0] - c[0]) * (y - c[1]) - (a[1] - c[1]) * (x - c[0]));
          if (e0 >= 0 && e1 >= 0 && e2 >= 0) mask[size_t(y) * W + x] = 1;
        }
    }
  }
  return mask;
}

// Pixels where the two masks differ and no pixel of the other mask with this pixel's value
// lies within one pixel (3x3 neighbourhood): the silhouettes are more than a pixel apart.
struct Agreement {
  size_t inside_a = 0, inside_b = 0, differ = 0, beyond_one = 0;
};
Agreement compare(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b, int W, int H) {
  Agreement r;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t i = size_t(y) * W + x;
      r.inside_a += a[i];
      r.inside_b += b[i];
      if (a[i] == b[i]) continue;
      ++r.differ;
      bool near_a = false, near_b = false;  // a pixel of a (b) within one with b's (a's) value
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= W || yy >= H) continue;
          const size_t j = size_t(yy) * W + xx;
          near_a |= a[j] == b[i];
          near_b |= b[j] == a[i];
        }
      if (!(near_a && near_b)) ++r.beyond_one;
    }
  return r;
}

std::vector<uint8_t> alpha_mask(const Image& img) {
  std::vector<uint8_t> m(size_t(img.width) * img.height);
  for (size_t i = 0; i < m.size(); ++i) m[i] = img.rgba[i * 4 + 3] > 0.5f;
  return m;
}

// The whole grid fitted, so make_setup's camera (which rasterises the meshes) is the render's.
RenderSettings iso_settings(int size) {
  RenderSettings st = small_view(size, size);
  st.fusion = Fusion::Iso;
  st.camera.fit = CameraFit::Grid;
  return st;
}

}  // namespace

TEST(RenderIso, MatchesReferenceShadedAndUnshaded) {
  const Scene sc = balls_scene(3);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  RenderSettings st = iso_settings(48);
  st.height = 40;
  st.materials = {{{1, 0.2f, 0.1f}, 0.4f}, {{0.1f, 0.9f, 0.2f}, 0.0f}, {{0.2f, 0.4f, 1}, 0.7f}};
  for (bool shade : {false, true})
    for (float iso : {0.5f, 0.3f}) {
      st.shading = shade;
      st.iso = iso;
      SCOPED_TRACE(std::string(shade ? "shaded" : "unshaded") + " iso " + std::to_string(iso));
      const Image dev = r.render(st);
      expect_close(dev, render_reference(sc.grid, sc.planar, 3, st));
      float top = 0;
      for (size_t i = 3; i < dev.rgba.size(); i += 4) top = std::max(top, dev.rgba[i]);
      EXPECT_GT(top, 0.9f) << "the surfaces are drawn";
    }
}

// Point lights, attenuation and depth cueing on the surfaces: device against reference, and
// each one changes the picture (a test of the kernel's variant, not only of agreement).
TEST(RenderIso, PointLightsAttenuationAndDepthCueMatchTheReference) {
  const Scene sc = balls_scene(3);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  RenderSettings st = iso_settings(48);
  st.height = 40;
  st.materials = {{{1, 0.2f, 0.1f}, 0.4f}, {{0.1f, 0.9f, 0.2f}, 0.0f}, {{0.2f, 0.4f, 1}, 0.7f}};
  const Image plain = r.render(st);
  auto differs = [&](const Image& a) {
    double most = 0;
    for (size_t i = 0; i < a.rgba.size(); ++i)
      most = std::max(most, double(std::fabs(a.rgba[i] - plain.rgba[i])));
    return most;
  };
  RenderSettings lit = st;
  Light near;
  near.point = true;
  near.position = {40, 30, -20};  // right of, above and in front of the eye
  lit.lights = {near};
  SCOPED_TRACE("point light");
  Image dev = r.render(lit);
  expect_close(dev, render_reference(sc.grid, sc.planar, 3, lit));
  EXPECT_GT(differs(dev), 0.05);
  lit.attenuation = {1, 0.05f, 0.002f};
  SCOPED_TRACE("point light, attenuated");
  const Image attenuated = r.render(lit);
  expect_close(attenuated, render_reference(sc.grid, sc.planar, 3, lit));
  double darker = 0;
  for (size_t i = 0; i < dev.rgba.size(); i += 4) darker += dev.rgba[i] - attenuated.rgba[i];
  EXPECT_GT(darker, 0) << "attenuation dims the lit surfaces";
  RenderSettings cue = st;
  cue.depth_cue = 0.8f;
  cue.background = {0.2f, 0.3f, 0.4f, 1};
  for (bool shade : {true, false}) {
    cue.shading = shade;
    SCOPED_TRACE(shade ? "depth cue, shaded" : "depth cue, unshaded");
    dev = r.render(cue);
    expect_close(dev, render_reference(sc.grid, sc.planar, 3, cue));
  }
  cue.shading = true;
  RenderSettings same_bg = st;
  same_bg.background = cue.background;
  const Image before = r.render(same_bg);
  double most = 0;
  const Image cued = r.render(cue);
  for (size_t i = 0; i < cued.rgba.size(); ++i)
    most = std::max(most, double(std::fabs(cued.rgba[i] - before.rgba[i])));
  EXPECT_GT(most, 0.05) << "depth cueing blends the surfaces toward the background";
  RenderSettings hybrid = st;
  hybrid.model = ShadingModel::Hybrid;
  EXPECT_THROW(r.render(hybrid), Error);
}

TEST(RenderIso, EmptySpaceSkippingKeepsTheImageAndSkipsSamples) {
  // Two small balls in a larger grid, so most bricks hold no surface (a solid ball's inside
  // holds none either).
  Scene sc{grid_of({64, 56, 48}, {1, 1, 1}), {}, 3};
  sc.planar.resize(sc.grid.voxels() * 3);
  for (int k = 0; k < 3; ++k)
    for (int z = 0; z < 48; ++z)
      for (int y = 0; y < 56; ++y)
        for (int x = 0; x < 64; ++x)
          sc.planar[k * sc.grid.voxels() + sc.grid.index(x, y, z)] =
              ball(x, y, z, {18 + 12.0 * k, 20 + 6.0 * k, 24}, 11 - 2.5 * k, 1.0);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  RenderSettings st = iso_settings(48);
  st.materials = {{{1, 0.2f, 0.1f}, 0.4f}, {{0.1f, 0.9f, 0.2f}, 0.3f}, {{0.2f, 0.4f, 1}, 0.7f}};
  st.skip_empty = false;
  const Image all = r.render(st);
  const long long all_samples = r.last_stats().samples;
  st.skip_empty = true;
  const Image skipped = r.render(st);
  EXPECT_LT(r.last_stats().samples, all_samples);
  for (size_t i = 0; i < all.rgba.size(); ++i)
    ASSERT_NEAR(skipped.rgba[i], all.rgba[i], 1e-5) << "pixel " << i / 4;
}

TEST(RenderIso, NestedSurfacesCompositeInDepthOrderWhateverTheSlotOrder) {
  // Outer ball (red, alpha 0.5) around an inner ball (blue, opaque); the centre ray meets the
  // outer surface, then the inner one: (0.5 red + 0.5 blue), depth at the outer surface.
  const Grid g = grid_of({48, 48, 48}, {1, 1, 1});
  const double Ro = 16, Ri = 8;
  std::vector<float> outer(g.voxels()), inner(g.voxels());
  for (int z = 0; z < 48; ++z)
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 48; ++x) {
        outer[g.index(x, y, z)] = ball(x, y, z, {23.5, 23.5, 23.5}, Ro);
        inner[g.index(x, y, z)] = ball(x, y, z, {23.5, 23.5, 23.5}, Ri);
      }
  RenderSettings st = iso_settings(33);
  st.camera.orthographic = true;
  st.camera.distance_mm = 80;
  st.camera.ortho_height_mm = 66;  // 2 mm pixels
  st.shading = false;
  st.term_alpha = 2;
  for (bool outer_first : {true, false}) {
    SCOPED_TRACE(outer_first ? "outer in slot 0" : "inner in slot 0");
    std::vector<float> planar = outer_first ? outer : inner;
    const auto& second = outer_first ? inner : outer;
    planar.insert(planar.end(), second.begin(), second.end());
    const Material red{{1, 0, 0}, 0.5f}, blue{{0, 0, 1}, 1.0f};
    st.materials =
        outer_first ? std::vector<Material>{red, blue} : std::vector<Material>{blue, red};
    const Image img = VolumeRenderer(Device::open(), g, planar, 2).render(st);
    const size_t c = size_t(16) * 33 + 16;
    EXPECT_NEAR(img.rgba[c * 4 + 0], 0.5, 1e-3);
    EXPECT_NEAR(img.rgba[c * 4 + 2], 0.5, 1e-3);
    EXPECT_NEAR(img.rgba[c * 4 + 3], 1.0, 1e-5);
    // p = 0.5 exactly at r = Ro; bisection + linear zero within 0.05 voxel.
    EXPECT_NEAR(img.depth[c], 80 - Ro, 0.05);
    const Image ref = render_reference(g, planar, 2, st);
    EXPECT_NEAR(ref.depth[c], img.depth[c], 1e-3);
    // A ray through the outer shell only: red front and back, 1 - 0.5^2 = 0.75 over black.
    const size_t s = size_t(16) * 33 + 16 + 6;  // 12 mm off the centre: Ri < 12 < Ro
    EXPECT_NEAR(img.rgba[s * 4 + 3], 1.0, 1e-5) << "opaque background";
    EXPECT_NEAR(img.rgba[s * 4 + 0], 0.75, 1e-3);
    EXPECT_NEAR(img.rgba[s * 4 + 2], 0.0, 1e-3);
  }
}

TEST(RenderIso, SphereSilhouetteMatchesMarchingCubesAt512) {
  const Grid g = grid_of({48, 44, 40}, {0.8, 0.9, 1.2});
  std::vector<float> p(g.voxels());
  for (int z = 0; z < 40; ++z)
    for (int y = 0; y < 44; ++y)
      for (int x = 0; x < 48; ++x)
        p[g.index(x, y, z)] =
            float(0.5 + 0.5 * std::tanh((15.0 - std::sqrt(std::pow((x - 23.5) * 0.8, 2) +
                                                          std::pow((y - 21.3) * 0.9, 2) +
                                                          std::pow((z - 19.6) * 1.2, 2))) /
                                        1.5));
  auto device = Device::open();
  const Mesh mesh = MarchingCubes(device).extract(g, p);
  ASSERT_GT(mesh.triangle_count(), 1000u);
  RenderSettings st = iso_settings(512);
  st.shading = false;
  st.background = {0, 0, 0, 0};
  st.materials = {{{1, 1, 1}, 0.6f}};
  for (bool ortho : {false, true}) {
    SCOPED_TRACE(ortho ? "orthographic" : "perspective");
    st.camera.orthographic = ortho;
    const Image img = VolumeRenderer(device, g, p, 1).render(st);
    const auto setup = render_detail::make_setup(g, 1, st);
    const Agreement a = compare(alpha_mask(img), rasterise({mesh}, setup.params), 512, 512);
    std::printf(
        "[ iso vs mesh ] sphere %s 512^2: %zu / %zu pixels inside, %zu differ, %zu more "
        "than a pixel from the other silhouette\n",
        ortho ? "ortho" : "persp", a.inside_a, a.inside_b, a.differ, a.beyond_one);
    EXPECT_GT(a.inside_a, 20000u);
    EXPECT_EQ(a.beyond_one, 0u);
    EXPECT_LE(a.differ, a.inside_a / 200) << "the silhouettes differ on at most 0.5% of the area";
  }
}

TEST(RenderIso, PhantomSilhouettesMatchMarchingCubesAt512) {
  PhantomParams pp;
  pp.dims = {66, 60, 78};
  const Phantom ph = make_phantom(pp);
  auto device = Device::open();
  VolumeRenderer r(device, ph.study.grid, planar_floats(ph.fractions), kPhantomTissues);
  RenderSettings st = iso_settings(512);
  st.shading = false;
  st.background = {0, 0, 0, 0};
  st.materials.assign(kPhantomTissues, Material{{1, 1, 1}, 0});
  MarchingCubes mc(device);
  // Each kidney tissue alone, then all three (the union of their meshes): the fitted view at
  // the default step and at one voxel (bisection keeps the surfaces; at 2 voxels thin parts
  // are missed), then zoomed 2x (the kidney fills half the image, ~3 pixels per voxel).
  // What differs by more than a pixel there is where marching cubes' piecewise-linear
  // surface and the trilinear one the rays see part at thin spots of the box-filtered
  // fractions (more samples do not remove it).
  const float views[3][2] = {{1, 0.5f}, {1, 1.0f}, {2, 0.5f}};
  for (const auto& view : views)
    for (int t : {int(Cortex), int(Medulla), int(Collecting), -1}) {
      st.camera.zoom = view[0];
      st.step_vox = view[1];
      SCOPED_TRACE((t < 0 ? "all kidney tissues" : phantom_tissue_name(t)) + std::string(" zoom ") +
                   std::to_string(view[0]) + " step " + std::to_string(view[1]));
      std::vector<Mesh> meshes;
      for (int k = 0; k < kPhantomTissues; ++k) {
        const bool on = t < 0 ? (k == Cortex || k == Medulla || k == Collecting) : k == t;
        st.materials[k].opacity = on ? 0.6f : 0;
        if (on) meshes.push_back(mc.extract(ph.study.grid, ph.fractions[k].to_float()));
      }
      const Image img = r.render(st);
      const auto setup = render_detail::make_setup(ph.study.grid, kPhantomTissues, st);
      const Agreement a = compare(alpha_mask(img), rasterise(meshes, setup.params), 512, 512);
      std::printf(
          "[ iso vs mesh ] phantom %s zoom %.0f step %.1f 512^2: %zu / %zu pixels inside, %zu "
          "differ, %zu "
          "more than a pixel from the other silhouette\n",
          t < 0 ? "kidney" : phantom_tissue_name(t), view[0], view[1], a.inside_a, a.inside_b,
          a.differ, a.beyond_one);
      EXPECT_GT(a.inside_a, 2000u);
      EXPECT_LE(a.beyond_one, a.inside_a / 5000) << "at most 0.02% beyond a pixel";
    }
}

TEST(RenderIso, NamesAndBadSettings) {
  EXPECT_EQ(parse_fusion("iso"), Fusion::Iso);
  EXPECT_EQ(parse_fusion("iso-surface"), Fusion::Iso);
  EXPECT_STREQ(fusion_name(Fusion::Iso), "iso");
  EXPECT_TRUE(is_material_mode(Fusion::Iso));
  const Grid g = grid_of({4, 4, 4}, {1, 1, 1});
  const std::vector<float> p(g.voxels(), 0.5f);
  RenderSettings st = iso_settings(8);
  st.materials = {{{1, 1, 1}, 0.5f}};
  st.iso = 1.5f;
  EXPECT_THROW(render_reference(g, p, 1, st), Error);
  st.iso = 0.5f;
  st.iso_steps = -1;
  EXPECT_THROW(render_reference(g, p, 1, st), Error);
}

TEST(RenderIso, CommandLineRendersSurfaces) {
  const std::string dir = std::string(VOXFUSE_TEST_TMP) + "/RenderIso.CommandLine";
  const std::string cli = VOXFUSE_CLI;
  ASSERT_EQ(std::system(("rm -rf " + dir + " && mkdir -p " + dir + " && " + cli +
                         " phantom -q --dims 40 36 48 -o " + dir + "/ph > /dev/null")
                            .c_str()),
            0);
  const std::string render = cli + " render -q --size 48 40 --probs " + dir + "/ph --mode iso";
  ASSERT_EQ(std::system((render + " --iso 0.4 -o " + dir + "/s.exr > /dev/null").c_str()), 0);
  const Image img = read_image(dir + "/s.exr");
  float top = 0;
  for (size_t i = 0; i < img.rgba.size(); ++i)
    if (i % 4 != 3) top = std::max(top, img.rgba[i]);
  EXPECT_GT(top, 0.2f) << "the kidney's surfaces are visible";
  EXPECT_NE(std::system((render + " --iso 1.5 -o " + dir + "/x.png 2> /dev/null").c_str()), 0);
}
