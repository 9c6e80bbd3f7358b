// Per-material surface coefficients (RenderSettings::surfaces): device against the scalar
// reference for every fusion method, the first paper's modes and iso under the declared
// tolerance (render_test_util.hpp), an analytic slab whose materials differ only in k_s and
// shininess, the build options of the default and the one-line errors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "render/raycast/raycast_setup.hpp"
#include "render_test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

using namespace voxfuse;
using voxfuse::test::expect_close;
using voxfuse::test::grid_of;
using voxfuse::test::max_diff;
using voxfuse::test::small_view;

namespace {

RenderSettings small() {
  RenderSettings st = small_view();
  // A second, oblique light, so highlights fall where N.H < 1 and the shininess counts.
  st.lights = {Light{}, Light{{1, 1, 0.5f}, {0.6f, 0.5f, 0.3f}}};
  return st;
}
// Three materials (the middle one transparent: slot 1 reads volume 2) and three channel TFs.
void three_of_each(RenderSettings& st) {
  st.materials = {{{1, 0.2f, 0.1f}, 0.3f}, {{0.1f, 0.9f, 0.2f}, 0.0f}, {{0.2f, 0.4f, 1}, 0.7f}};
  const std::array<float, 3> hue[3] = {{1, 0.3f, 0.1f}, {0.2f, 1, 0.3f}, {0.3f, 0.4f, 1}};
  for (int k = 0; k < 3; ++k)
    st.tfs.push_back({{{0.1f, {0, 0, 0, 0}},
                       {0.6f, {hue[k][0], hue[k][1], hue[k][2], 0.4f}},
                       {1.0f, {1, 1, 1, 0.8f}}}});
  st.study_tf = {{{0.0f, {0, 0, 0, 0}}, {0.8f, {1, 0.8f, 0.5f, 0.6f}}}};
}
// Three clearly different materials: matte, glossy, shiny and dim.
std::vector<Surface> three_surfaces() {
  return {{0.05f, 0.9f, 0.0f, 4}, {0.4f, 0.3f, 0.9f, 60}, {0.1f, 0.5f, 0.8f, 7}};
}

}  // namespace

TEST(RenderSurfaces, EveryMethodMatchesTheReferenceAndUsesTheSlotsCoefficients) {
  const test::Blobs b = test::blob_scene(3);
  VolumeRenderer r(Device::open(), b.grid, b.planar, 3);
  RenderSettings st = small();
  three_of_each(st);
  for (int f = int(Fusion::Composed); f <= int(Fusion::Iso); ++f)
    for (Decision d : {Decision::MaxProperty, Decision::Proportional}) {
      st.fusion = Fusion(f);
      st.decision = d;
      if (d == Decision::Proportional && !is_mpp(st.fusion)) continue;  // OPP: as max
      SCOPED_TRACE(std::string(fusion_name(st.fusion)) + " " + decision_name(d));
      st.surfaces.clear();
      const Image plain = r.render(st);
      st.surfaces = three_surfaces();
      const auto setup = render_detail::make_setup(b.grid, 3, st);
      EXPECT_NE(setup.options.find(" -D VF_SURFACES=1"), std::string::npos) << setup.options;
      const Image dev = r.render(st);
      expect_close(dev, render_reference(b.grid, b.planar, 3, st));
      EXPECT_GT(max_diff(dev, plain), 0.02) << "the per-slot coefficients change the image";
    }
}

TEST(RenderSurfaces, ShadingExtrasWithPerSlotCoefficientsMatchTheReference) {
  // Hybrid, point lights with attenuation and depth cueing, and a range-table decision whose
  // weights do not sum to 1.
  const test::Blobs b = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), b.grid, b.planar, 3);
  RenderSettings st = small();
  three_of_each(st);
  st.surfaces = three_surfaces();
  st.model = ShadingModel::Hybrid;
  st.hybrid_gradient = 0.4f;
  for (Fusion f : {Fusion::GradientOpacity, Fusion::MF_OPP, Fusion::SF_MPP}) {
    st.fusion = f;
    SCOPED_TRACE(std::string("hybrid ") + fusion_name(f));
    expect_close(r.render(st), render_reference(b.grid, b.planar, 3, st));
  }
  st.model = ShadingModel::Phong;
  st.lights[1].point = true;
  st.lights[1].position = {10, 20, 5};
  st.attenuation = {1, 0.01f, 0};
  st.depth_cue = 0.5f;
  for (Fusion f : {Fusion::ClassDecision, Fusion::PF_MPP, Fusion::CF_MPP}) {
    st.fusion = f;
    SCOPED_TRACE(std::string("point light ") + fusion_name(f));
    expect_close(r.render(st), render_reference(b.grid, b.planar, 3, st));
  }
  st.fusion = Fusion::MF_MPP;
  st.decision = Decision::Ranges;
  st.ranges = parse_range_table(
      R"({"ranges": [{"when": {"p1": [0.3, null]}, "weights": [1.5, 0, 0.5]}],
          "default": [0, 0.5, 0.5]})",
      3, true, decision_inputs(st.fusion), "test");
  const Image dev = r.render(st);
  expect_close(dev, render_reference(b.grid, b.planar, 3, st));
}

TEST(RenderSurfaces, HighlightsFollowEachMaterialsCoefficientsOnASlab) {
  // Two channels on a 16 x 20 x 16 grid of 1 mm voxels, seen orthographically along +y so
  // that pixel column x looks down voxel column x: channel 0 alone for x < 5, both for
  // 5 <= x < 10, channel 1 alone beyond. Columns 2, 7 and 12 have zero gradients (N = V);
  // with one light 45 degrees to the right, N.L = cos 45 and N.H = cos 22.5, so an opaque
  // grey c = 0.5 gives ka c + kd c N.L + ks (N.H)^n.
  const Grid g = grid_of({16, 20, 16}, {1, 1, 1});
  std::vector<float> v(g.voxels() * 2);
  for (int z = 0; z < 16; ++z)
    for (int y = 0; y < 20; ++y)
      for (int x = 0; x < 16; ++x) {
        v[g.index(x, y, z)] = x < 10 ? 1.0f : 0.0f;
        v[g.voxels() + g.index(x, y, z)] = x >= 5 ? 1.0f : 0.0f;
      }
  RenderSettings st;
  st.width = st.height = 16;
  st.camera.orthographic = true;
  st.camera.ortho_height_mm = 16;
  st.term_alpha = 2;
  st.lights = {Light{{1, 0, 1}, {1, 1, 1}}};
  const TransferFunction grey = {{{0.0f, {0.5f, 0.5f, 0.5f, 0}}, {1.0f, {0.5f, 0.5f, 0.5f, 1}}}};
  st.tfs = {grey, grey};
  const Surface dull{0.1f, 0.5f, 0.2f, 4}, shiny{0.1f, 0.5f, 0.6f, 40};
  const double nl = std::cos(M_PI / 4), nh = std::cos(M_PI / 8);
  auto phong = [&](const Surface& k, double c = 0.5) {
    return c * k.ka + c * k.kd * nl + k.ks * std::pow(nh, k.shininess);
  };
  const Surface mix{0.1f, 0.5f, 0.4f, 22};  // the two mixed half and half
  auto red = [](const Image& img, int x) { return img.rgba[(size_t(8) * img.width + x) * 4]; };
  VolumeRenderer r(Device::open(), g, v, 2);
  for (Fusion f : {Fusion::PF_OPP, Fusion::MF_OPP, Fusion::MF_MPP, Fusion::CF_OPP}) {
    st.fusion = f;
    st.decision = f == Fusion::MF_MPP ? Decision::Proportional : Decision::MaxProperty;
    SCOPED_TRACE(fusion_name(f));
    st.surfaces = {dull, shiny};
    const Image dev = r.render(st), ref = render_reference(g, v, 2, st);
    // Where both are present OPP picks channel 0 (ties keep the first), MPP mixes them.
    const double both = f == Fusion::MF_MPP ? phong(mix) : phong(dull);
    for (const Image* img : {&dev, &ref}) {
      EXPECT_NEAR(red(*img, 2), phong(dull), 1e-4);
      EXPECT_NEAR(red(*img, 7), both, 1e-4);
      EXPECT_NEAR(red(*img, 12), phong(shiny), 1e-4);
    }
    EXPECT_GT(phong(dull) - phong(shiny), 0.1) << "the shiny material's highlight is narrower";
    // Channel 1 back to the cluster's coefficients: channel 0's pixels are the same bits.
    st.surfaces = {dull, Surface{st.ka, st.kd, st.ks, st.shininess}};
    const Image half = r.render(st);
    EXPECT_EQ(red(half, 2), red(dev, 2));
    EXPECT_NE(red(half, 12), red(dev, 12));
  }
  // The same volumes as probabilities (composed): the coefficients mix by p_k / sum p_k, so
  // half and half where both are 1 (colour 0.5 + 0.5 = 1), each alone elsewhere.
  st.fusion = Fusion::Composed;
  st.materials = {{{0.5f, 0.5f, 0.5f}, 1}, {{0.5f, 0.5f, 0.5f}, 1}};
  st.surfaces = {dull, shiny};
  for (const Image& img : {r.render(st), render_reference(g, v, 2, st)}) {
    EXPECT_NEAR(red(img, 2), phong(dull), 1e-4);
    EXPECT_NEAR(red(img, 7), phong(mix, 1.0), 1e-4);
    EXPECT_NEAR(red(img, 12), phong(shiny), 1e-4);
  }
}

TEST(RenderSurfaces, TheDefaultKeepsItsBuildOptions) {
  const test::Blobs b = test::blob_scene(3);
  RenderSettings st = small();
  three_of_each(st);
  const std::string plain =
      "-D VF_NPROPS=2 -D VF_NGRAD=1 -D VF_FUSION=0 -D VF_DECISION=0 -D VF_SHADING=1";
  EXPECT_EQ(render_detail::make_setup(b.grid, 3, st).options, plain);
  EXPECT_EQ(render_detail::make_setup(b.grid, 3, st).params.surfaces, 0);
  // Every slot with the cluster's coefficients, or a differing one only on the transparent
  // material (never sampled): the same program.
  const Surface cluster{st.ka, st.kd, st.ks, st.shininess};
  st.surfaces = {cluster, cluster, cluster};
  EXPECT_EQ(render_detail::make_setup(b.grid, 3, st).options, plain);
  st.surfaces[1] = {0.9f, 0.1f, 0.9f, 3};
  auto s = render_detail::make_setup(b.grid, 3, st);
  EXPECT_EQ(s.options, plain);
  // Each slot's coefficients are its own volume's: slot 1 holds volume 2's.
  st.surfaces[2] = {0.3f, 0.2f, 0.7f, 9};
  s = render_detail::make_setup(b.grid, 3, st);
  EXPECT_EQ(s.options, plain + " -D VF_SURFACES=1");
  EXPECT_EQ(s.params.surface[1][2], 0.7f);
  EXPECT_EQ(s.params.surface[1][3], 9.0f);
  EXPECT_EQ(s.params.surface[0][2], cluster.ks);
  // Unlit models read no coefficient.
  st.model = ShadingModel::EmissionAbsorption;
  EXPECT_EQ(render_detail::make_setup(b.grid, 3, st).options.find("VF_SURFACES"),
            std::string::npos);
  // Channels: the same rule, the same string as before without surfaces.
  st = small();
  three_of_each(st);
  st.fusion = Fusion::PF_OPP;
  EXPECT_EQ(render_detail::make_setup(b.grid, 3, st).options,
            "-D VF_NPROPS=3 -D VF_NGRAD=3 -D VF_FUSION=3 -D VF_DECISION=0 -D VF_SHADING=1");
}

TEST(RenderSurfaces, BadSurfacesAreOneLineErrors) {
  const test::Blobs b = test::blob_scene(3);
  RenderSettings st = small();
  three_of_each(st);
  auto fails = [&](std::vector<Surface> surfaces, const std::string& part) {
    RenderSettings s = st;
    s.surfaces = std::move(surfaces);
    try {
      render_detail::make_setup(b.grid, 3, s);
      ADD_FAILURE() << "no error for " << part;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  };
  const Surface ok;
  fails({ok, ok}, "render: 2 surfaces for 3 volumes");
  fails({ok, {0.1f, 0.5f, -0.2f, 10}, ok}, "render: surface 1 ks must be finite and >= 0");
  fails({ok, ok, {std::numeric_limits<float>::quiet_NaN(), 0.5f, 0.2f, 10}},
        "render: surface 2 ka must be finite");
  fails({{0.1f, std::numeric_limits<float>::infinity(), 0.2f, 10}, ok, ok}, "surface 0 kd");
  fails({ok, ok, {0.1f, 0.5f, 0.2f, 0}}, "render: surface 2 shininess must be finite and positive");
}
