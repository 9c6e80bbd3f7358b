// Ray casting (kernels/raycast.cl) against analytic truth and its scalar reference.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "common/raycast_shared.h"
#include "core/test_hooks.hpp"
#include "render/raycast/raycast_setup.hpp"
#include "render_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

using namespace voxfuse;
using voxfuse::test::expect_close;
using voxfuse::test::grid_of;
using voxfuse::test::small_view;

namespace {

RenderSettings small_settings() {
  RenderSettings st = small_view();
  st.step_vox = 0.5f;
  return st;
}

// Compares device and reference under the declared tolerance, naming the worst pixel.
float centre_alpha(const Image& img) {
  return img.rgba[(size_t(img.height / 2) * img.width + img.width / 2) * 4 + 3];
}

}  // namespace

TEST(Render, HomogeneousSlabMatchesBeerLambert) {
  // One material everywhere, alpha per ref_mm; the centre ray crosses ny * sy = 20 * 1.5 mm.
  const Grid g = grid_of({6, 20, 6}, {1.0, 1.5, 1.0});
  const std::vector<float> ones(g.voxels(), 1.0f);
  RenderSettings st;
  st.width = st.height = 9;
  st.camera.orthographic = true;
  st.shading = false;
  st.term_alpha = 2;  // no early termination
  st.background = {0, 0, 0, 0};
  st.materials = {{{0.2f, 0.6f, 1.0f}, 0.05f}};
  auto device = Device::open();
  VolumeRenderer r(device, g, ones, 1);
  for (float step : {0.5f, 0.37f, 1.0f}) {
    st.step_vox = step;
    const Image img = r.render(st);
    const double want = 1 - std::pow(1 - 0.05, 20 * 1.5 / 1.0);  // ref_mm = min spacing
    EXPECT_NEAR(centre_alpha(img), want, 1e-4) << "step " << step;
    const float* c = &img.rgba[(4 * 9 + 4) * 4];
    EXPECT_NEAR(c[1] / c[2], 0.6, 1e-4) << "straight colour is the material's";
    EXPECT_NEAR(centre_alpha(render_reference(g, ones, 1, st)), want, 1e-4);
  }
}

TEST(Render, SphereSilhouetteAndDepthAreRight) {
  // p = 1 inside radius R with a one-voxel ramp; opaque material; orthographic 0.5 mm pixels.
  const Grid g = grid_of({40, 40, 40}, {1, 1, 1});
  const double R = 12;
  std::vector<float> p(g.voxels());
  for (int z = 0; z < 40; ++z)
    for (int y = 0; y < 40; ++y)
      for (int x = 0; x < 40; ++x) {
        const double r =
            std::sqrt(std::pow(x - 19.5, 2) + std::pow(y - 19.5, 2) + std::pow(z - 19.5, 2));
        p[g.index(x, y, z)] = float(std::clamp(R + 0.5 - r, 0.0, 1.0));
      }
  RenderSettings st;
  st.width = st.height = 80;
  st.camera.orthographic = true;
  st.camera.ortho_height_mm = 40;
  st.camera.distance_mm = 60;
  st.shading = false;
  st.background = {0, 0, 0, 0};
  st.materials = {{{1, 1, 1}, 1.0f}};
  const Image img = VolumeRenderer(Device::open(), g, p, 1).render(st);
  int inside = 0;
  for (int i = 0; i < 80 * 80; ++i) inside += img.rgba[i * 4 + 3] > 0.5f;
  const double radius = std::sqrt(inside / M_PI) * 0.5;
  // Grazing rays gather the ramp's outer half too, so the silhouette lies a little outside
  // R (12.6 measured); a wrong clip, spacing or camera scale misses by whole voxels.
  EXPECT_NEAR(radius, R, 0.75) << inside << " pixels inside the silhouette";
  // The centre ray meets the surface at distance - R (p passes 0.5 at r = R).
  const float z = img.depth[40 * 80 + 40];
  EXPECT_NEAR(z, 60 - R, 1.0);
  EXPECT_TRUE(std::isinf(img.depth[0])) << "a ray that hits nothing has infinite depth";
}

TEST(Render, TrilinearSamplingOfLinearFieldIsExact) {
  Grid g = grid_of({7, 5, 4}, {1, 1, 1});
  std::vector<float> f(g.voxels());
  for (int z = 0; z < 4; ++z)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 7; ++x) f[g.index(x, y, z)] = 0.5f * x - 0.25f * y + 2.0f * z + 1;
  render_detail::Setup s = render_detail::make_setup(g, 1, [] {
    RenderSettings st;
    st.materials = {{{1, 1, 1}, 1}};
    return st;
  }());
  for (float x = 0; x <= 6; x += 0.37f)
    for (float y = 0; y <= 4; y += 0.61f)
      for (float z = 0; z <= 3; z += 0.29f) {
        const VfLerp l = vf_lerp_at(&s.params, vf_vec3(x, y, z));
        ASSERT_NEAR(vf_lerp(f.data(), l, 1, 0), 0.5 * x - 0.25 * y + 2 * z + 1, 1e-5)
            << x << "," << y << "," << z;
      }
}

TEST(Render, SobelOfLinearFieldIsItsWorldGradient) {
  const Grid g = grid_of({9, 8, 7}, {0.5, 2.0, 1.25});
  std::vector<float> f(g.voxels());
  for (int z = 0; z < 7; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 9; ++x) f[g.index(x, y, z)] = 1.0f * x + 3.0f * y - 2.0f * z;
  RenderSettings st;
  st.materials = {{{1, 1, 1}, 1}};
  const auto s = render_detail::make_setup(g, 1, st);
  const auto grad = render_detail::sobel_reference(s.params, f.data());
  const size_t i = g.index(4, 4, 3) * 4;  // interior voxel
  EXPECT_NEAR(grad[i + 0], 1.0 / 0.5, 1e-5);
  EXPECT_NEAR(grad[i + 1], 3.0 / 2.0, 1e-5);
  EXPECT_NEAR(grad[i + 2], -2.0 / 1.25, 1e-5);
}

TEST(Render, MaterialModesMatchReference) {
  const test::Blobs sc = test::blob_scene(3);
  auto device = Device::open();
  VolumeRenderer r(device, sc.grid, sc.planar, 3);
  RenderSettings st = small_settings();
  st.materials = {{{1, 0.2f, 0.1f}, 0.3f}, {{0.1f, 0.9f, 0.2f}, 0.0f}, {{0.2f, 0.4f, 1}, 0.7f}};
  for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision})
    for (bool shade : {false, true}) {
      st.fusion = f;
      st.shading = shade;
      SCOPED_TRACE(std::string(fusion_name(f)) + (shade ? " shaded" : " unshaded"));
      expect_close(r.render(st), render_reference(sc.grid, sc.planar, 3, st));
    }
}

TEST(Render, FusionMethodsMatchReference) {
  const test::Blobs sc = test::blob_scene(3);
  auto device = Device::open();
  VolumeRenderer r(device, sc.grid, sc.planar, 3);
  RenderSettings st = small_settings();
  const std::array<float, 3> hue[3] = {{1, 0.3f, 0.1f}, {0.2f, 1, 0.3f}, {0.3f, 0.4f, 1}};
  for (int k = 0; k < 3; ++k)
    st.tfs.push_back({{{0.1f, {0, 0, 0, 0}},
                       {0.6f, {hue[k][0], hue[k][1], hue[k][2], 0.4f}},
                       {1.0f, {1, 1, 1, 0.8f}}}});
  st.study_tf = {{{0.0f, {0, 0, 0, 0}}, {0.8f, {1, 0.8f, 0.5f, 0.6f}}}};
  st.weights = {0.5f, 0.3f, 0.2f};
  st.fixed_index = 1;
  for (int f = int(Fusion::PF_OPP); f <= int(Fusion::CF_MPP); ++f)
    for (Decision d : {Decision::MaxProperty, Decision::Proportional, Decision::Fixed}) {
      st.fusion = Fusion(f);
      st.decision = d;
      st.shading = d != Decision::Proportional;  // cover both
      SCOPED_TRACE(std::string(fusion_name(st.fusion)) + " " + decision_name(d));
      expect_close(r.render(st), render_reference(sc.grid, sc.planar, 3, st));
    }
}

TEST(Render, EarlyTerminationStaysWithinItsBound) {
  const test::Blobs sc = test::blob_scene(2);
  RenderSettings st = small_settings();
  st.materials = {{{1, 0.5f, 0.2f}, 0.9f}, {{0.2f, 0.5f, 1}, 0.9f}};
  st.term_alpha = 2;
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 2);
  const Image full = r.render(st);
  const long long full_samples = r.last_stats().samples;
  st.term_alpha = 0.95f;
  const Image early = r.render(st);
  EXPECT_LT(r.last_stats().samples, full_samples);
  // What is left behind the threshold weighs at most 1 - 0.95 (opaque background).
  for (size_t i = 0; i < full.rgba.size(); ++i)
    ASSERT_NEAR(early.rgba[i], full.rgba[i], 0.05 + 1e-4) << "pixel " << i / 4;
}

TEST(Render, TransferTableFollowsPiecewiseLinearFunction) {
  TransferFunction tf{{{-100, {0, 0, 0, 0}}, {40, {1, 0.5f, 0, 0.2f}}, {300, {1, 1, 1, 1}}}};
  EXPECT_FLOAT_EQ(tf.eval(40)[1], 0.5f);
  EXPECT_FLOAT_EQ(tf.eval(-500)[3], 0.0f);
  EXPECT_FLOAT_EQ(tf.eval(170)[3], 0.6f);
  const Grid g = grid_of({4, 4, 4}, {1, 1, 1});
  RenderSettings st;
  st.fusion = Fusion::PF_OPP;
  st.tfs = {tf};
  const auto s = render_detail::make_setup(g, 1, st);
  // The 256-entry table is within 1/255 of the exact function everywhere (400 / 255 per step).
  for (float v = -120; v < 320; v += 3.3f) {
    const float x = std::clamp((v + 100) / 400.0f, 0.0f, 1.0f) * 255;
    const int i = std::min(int(x), 254);
    const float* e = &s.tf[i * 4];
    const float a = e[3] + (x - i) * (e[7] - e[3]);
    EXPECT_NEAR(a, tf.eval(v)[3], 1.0 / 255) << v;
  }
}

TEST(Render, BadSettingsAreOneLineErrors) {
  const Grid g = grid_of({4, 4, 4}, {1, 1, 1});
  const std::vector<float> p(g.voxels() * 2, 0.5f);
  RenderSettings st;
  st.materials = {{{1, 1, 1}, 0.5f}};
  EXPECT_THROW(render_reference(g, p, 2, st), Error);  // one material for two volumes
  st.materials = {{{1, 1, 1}, 0}, {{1, 1, 1}, 0}};
  EXPECT_THROW(render_reference(g, p, 2, st), Error);  // all transparent
  try {
    parse_fusion("PFX");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("PFX"), std::string::npos);
  }
  EXPECT_EQ(parse_fusion("p&gf_mpp"), Fusion::PGF_MPP);
  EXPECT_EQ(parse_fusion("CF-OPP"), Fusion::CF_OPP);
}

TEST(Render, CommandLineRendersProbabilitiesAndReportsBadModes) {
  const std::string dir = test::scratch_dir();
  const std::string cli = VOXFUSE_CLI;
  ASSERT_EQ(
      std::system((cli + " phantom -q --dims 40 36 48 -o " + dir + "/ph > /dev/null").c_str()), 0);
  const std::string render = cli + " render -q --size 48 40 --probs " + dir + "/ph";
  ASSERT_EQ(std::system((render + " --mode class -o " + dir + "/c.exr > /dev/null").c_str()), 0);
  const Image img = read_image(dir + "/c.exr");
  EXPECT_EQ(img.width, 48);
  EXPECT_EQ(img.height, 40);
  float top = 0;
  for (size_t i = 0; i < img.rgba.size(); ++i) {
    ASSERT_FALSE(std::isnan(img.rgba[i]));
    if (i % 4 != 3) top = std::max(top, img.rgba[i]);
  }
  EXPECT_GT(top, 0.2f) << "the kidney is visible";
  EXPECT_NE(std::system((render + " --mode PFX -o " + dir + "/x.png 2> /dev/null").c_str()), 0);
  EXPECT_NE(std::system((cli + " render -q " + dir + "/ph/excretory.nii.gz --mode class -o " + dir +
                         "/x.png 2> /dev/null")
                            .c_str()),
            0);
}

TEST(Render, EmptySpaceSkippingKeepsTheImageAndSkipsSamples) {
  const test::Blobs sc = test::blob_scene(3);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  RenderSettings st = small_settings();
  st.materials = {{{1, 0.2f, 0.1f}, 0.3f}, {{0.1f, 0.9f, 0.2f}, 0.5f}, {{0.2f, 0.4f, 1}, 0.7f}};
  st.tfs.assign(3, {{{0.3f, {0, 0, 0, 0}}, {1.0f, {1, 0.7f, 0.4f, 0.5f}}}});
  for (Fusion f : {Fusion::Composed, Fusion::ClassDecision, Fusion::PF_OPP, Fusion::CF_MPP}) {
    SCOPED_TRACE(fusion_name(f));
    st.fusion = f;
    st.skip_empty = false;
    const Image all = r.render(st);
    const long long all_samples = r.last_stats().samples;
    st.skip_empty = true;
    const Image skipped = r.render(st);
    EXPECT_LT(r.last_stats().samples, all_samples);
    for (size_t i = 0; i < all.rgba.size(); ++i)
      ASSERT_NEAR(skipped.rgba[i], all.rgba[i], 1e-5) << "pixel " << i / 4;
  }
}

TEST(Render, FastLog2AndExp2AreAccurate) {
  // Opacity correction and specular use them on both sides; the README quotes these bounds.
  for (float x = 1e-30f; x <= 1.0f; x *= 1.001f)
    ASSERT_NEAR(vf_fast_log2(x), std::log2(double(x)), 6e-6) << x;
  for (float y = -126; y <= 0; y += 0.0037f)
    ASSERT_NEAR(vf_fast_exp2(y) / std::exp2(double(y)), 1.0, 3e-7) << y;
  EXPECT_NEAR(vf_correct_alpha(0.3f, 2.5f), 1 - std::pow(0.7, 2.5), 1e-6);
}

TEST(Render, TransferFunctionJsonReadsBothFormats) {
  const TransferFunction own =
      parse_transfer_function(R"({"points": [[100, 1, 0, 0, 0.5], [0, 0, 0, 0, 0]]})", "own");
  ASSERT_EQ(own.points.size(), 2u);
  EXPECT_EQ(own.points[0].value, 0);  // sorted by value
  EXPECT_FLOAT_EQ(own.eval(50)[3], 0.25f);
  // A ParaView preset: colour and opacity merged on the union of their breakpoints.
  const TransferFunction pv = parse_transfer_function(
      R"([{"Name": "x", "RGBPoints": [0, 0, 0, 0, 600, 1, 0.5, 0.2],
           "Points": [0, 0, 0.5, 0, 300, 0.3, 0.5, 0, 600, 0.3, 0.5, 0]}])",
      "pv");
  ASSERT_EQ(pv.points.size(), 3u);
  EXPECT_FLOAT_EQ(pv.eval(300)[0], 0.5f);
  EXPECT_FLOAT_EQ(pv.eval(300)[3], 0.3f);
  try {
    parse_transfer_function(R"({"points": [[1, 2, 3]]})", "bad.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json: points[0]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_transfer_function("{not json", "broken.json"), Error);
}

// Device faults (injected; PoCL never refuses a work group): the 8x8 tiles of
// raycast_render shrink to 4x4 and the image stays the same, pixel for pixel.
TEST(DeviceFaults, RefusedTilesShrinkAndKeepTheImage) {
  const test::Blobs sc = test::blob_scene(2);
  RenderSettings st = small_settings();
  st.materials = {{{1, 0.5f, 0.2f}, 0.9f}, {{0.2f, 0.5f, 1}, 0.9f}};
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 2);
  // One ray per work item: 8x8 refused once, 4x4 runs; ray packets: 4x4 items refused, 2x2.
  for (int packet : {0, 16}) {
    st.packet = packet;
    const Image want = r.render(st);
    ASSERT_EQ(r.last_stats().packet, packet);
    inject_launch_faults(1, packet ? 8 : 16, CL_OUT_OF_RESOURCES);
    const Image got = r.render(st);
    const int faults = injected_launch_faults();
    inject_launch_faults(0, 0, 0);
    EXPECT_EQ(faults, 1) << "packet " << packet;
    EXPECT_EQ(got.rgba, want.rgba) << "packet " << packet;
    EXPECT_EQ(got.depth, want.depth) << "packet " << packet;
  }
}

TEST(DeviceFaults, VolumeLargerThanTheDeviceIsRefusedWithSizes) {
  const test::Blobs sc = test::blob_scene(2);
  auto d = Device::open();
  limit_memory(*d, 40000, 0);  // pretend 40000 bytes per allocation
  const std::string m = test::error_of([&] { VolumeRenderer(d, sc.grid, sc.planar, 2); });
  EXPECT_NE(m.find("render: render property volumes needs 44352 bytes in one buffer"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("allows at most 40000 bytes per allocation"), std::string::npos) << m;
}

// Non-finite voxels render as 0 (a warning counts them): the image equals the one with
// zeros there and holds no NaN, with gradients (Phong) on.
TEST(BadInput, NonFiniteVoxelsRenderAsZeroWithoutNanPixels) {
  test::Blobs sc = test::blob_scene(2);
  test::Blobs zero = sc;
  size_t k = 0;
  for (size_t i = 0; i < sc.planar.size(); i += 37, ++k) {
    sc.planar[i] = k % 3 == 0 ? NAN : k % 3 == 1 ? INFINITY : -INFINITY;
    zero.planar[i] = 0;
  }
  RenderSettings st = small_settings();
  st.materials = {{{1, 0.5f, 0.2f}, 0.9f}, {{0.2f, 0.5f, 1}, 0.9f}};
  auto d = Device::open();
  const Image got = VolumeRenderer(d, sc.grid, sc.planar, 2).render(st);
  const Image want = VolumeRenderer(d, zero.grid, zero.planar, 2).render(st);
  for (float v : got.rgba) ASSERT_TRUE(std::isfinite(v));
  for (float v : got.depth) ASSERT_FALSE(std::isnan(v));
  EXPECT_EQ(got.rgba, want.rgba);
  EXPECT_GT(centre_alpha(got), 0.1f) << "the blobs still show";
}

// No half-written output after an error: a turntable whose third frame write fails (injected
// after the temporary was written) exits non-zero and leaves frames 0 and 1, complete, and
// no temporary file.
TEST(RenderCli, FailedWriteLeavesNoPartialFile) {
  const std::string dir = test::scratch_dir(), cli = VOXFUSE_CLI;
  ASSERT_EQ(test::run(cli + " phantom -q --dims 32 28 36 -o " + dir + "/ph > /dev/null"), 0);
  const std::string cmd = cli + " render -q --size 32 24 --probs " + dir +
                          "/ph --mode class --turntable 4 -o " + dir + "/frames";
  EXPECT_NE(test::run("VOXFUSE_FAULT_WRITE=3 " + cmd + " 2> /dev/null"), 0);
  EXPECT_EQ(test::leftover_temporaries(dir + "/frames"), std::vector<std::string>{});
  for (const char* f : {"frame_000.png", "frame_001.png"})
    EXPECT_EQ(read_image(dir + "/frames/" + f).width, 32) << f;
  EXPECT_FALSE(std::filesystem::exists(dir + "/frames/frame_002.png"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/frames/frame_003.png"));
}

// A transparent material's volume is dropped before reading and uploading (cmd_render and
// scenes call this): visible pairs keep their order; all-transparent lists stay as they are,
// so the setup's "every material is transparent" error still names the problem.
TEST(RenderSetup, DropTransparentMaterials) {
  std::vector<std::string> files = {"bg", "fat", "cortex", "medulla"};
  std::vector<Material> mats(4);
  mats[2].opacity = 0.4f;
  mats[3].opacity = 1.0f;
  mats[3].colour = {0, 0, 1};
  drop_transparent(files, mats);
  ASSERT_EQ(files, (std::vector<std::string>{"cortex", "medulla"}));
  ASSERT_EQ(mats.size(), 2u);
  EXPECT_FLOAT_EQ(mats[0].opacity, 0.4f);
  EXPECT_FLOAT_EQ(mats[1].colour[2], 1.0f);
  std::vector<std::string> none = {"a", "b"};
  std::vector<Material> clear(2);
  drop_transparent(none, clear);
  EXPECT_EQ(none.size(), 2u);
  std::vector<Material> one(1);
  EXPECT_THROW(drop_transparent(none, one), Error);
}

// P&GF decides by the channels' |g|; the gradient of the norm gives every slot the same one,
// so the decision could only pick slot 0: the setup refuses the pair, naming both.
TEST(RenderSetup, PgfRefusesTheGradientOfTheNorm) {
  const Grid g = grid_of({6, 5, 4}, {1, 1, 1});
  RenderSettings st;
  st.tfs.assign(2, {{{0, {1, 1, 1, 0}}, {1, {1, 1, 1, 1}}}});
  st.study_tf = st.tfs[0];
  for (Fusion f : {Fusion::PGF_OPP, Fusion::PGF_MPP}) {
    SCOPED_TRACE(fusion_name(f));
    st.fusion = f;
    st.gradient_of_norm = false;
    EXPECT_EQ(test::error_of([&] { render_detail::make_setup(g, 2, st); }), "");
    st.gradient_of_norm = true;
    for (Decision d : {Decision::MaxProperty, Decision::Proportional}) {
      st.decision = d;
      EXPECT_EQ(test::error_of([&] { render_detail::make_setup(g, 2, st); }),
                std::string("render: P&GF fusion's ") + decision_name(d) +
                    " decision compares per-channel gradient magnitudes; the gradient of "
                    "the norm (gradient_of_norm) gives every channel the same one");
    }
    st.decision = Decision::Fixed;  // reads no |g|
    EXPECT_EQ(test::error_of([&] { render_detail::make_setup(g, 2, st); }), "");
    st.decision = Decision::MaxProperty;
  }
  st.fusion = Fusion::PF_OPP;  // its decision reads values: the norm only lights it
  EXPECT_EQ(test::error_of([&] { render_detail::make_setup(g, 2, st); }), "");
}

TEST(Render, PgfWithAFixedChoiceAndTheNormRendersAsPf) {
  // A fixed choice reads neither values nor |g|, so P&GF-OPP renders PF-OPP's image.
  const test::Blobs sc = test::blob_scene(2);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 2);
  RenderSettings st = small_settings();
  st.tfs = {{{{0.1f, {0, 0, 0, 0}}, {0.8f, {1, 0.5f, 0.2f, 0.6f}}}},
            {{{0.1f, {0, 0, 0, 0}}, {0.8f, {0.2f, 0.5f, 1, 0.6f}}}}};
  st.gradient_of_norm = true;
  st.decision = Decision::Fixed;
  st.fixed_index = 1;
  st.fusion = Fusion::PF_OPP;
  const Image pf = r.render(st);
  st.fusion = Fusion::PGF_OPP;
  const Image pgf = r.render(st);
  EXPECT_EQ(pgf.rgba, pf.rgba);
  expect_close(pgf, render_reference(sc.grid, sc.planar, 2, st));
}

// In the channel modes a non-finite voxel is empty space, whatever its transfer function
// gives at 0 (here opaque): a sample touching one adds nothing. The device (one ray per item
// and, on a CPU, ray packets) matches the reference, no pixel is NaN, and a volume of nothing
// but NaN renders as the background.
TEST(BadInput, NonFiniteChannelVoxelsAreEmptySpace) {
  test::Blobs sc = test::blob_scene(2);
  test::Blobs zero = sc;
  const int64_t G = sc.grid.voxels();
  for (int64_t i = 0; i < G; ++i)
    if (std::abs(i % sc.grid.dims[0] - sc.grid.dims[0] / 2) <= 2) {
      sc.planar[size_t(i)] = i % 2 ? NAN : INFINITY;  // a slab across channel 0
      zero.planar[size_t(i)] = 0;
    }
  RenderSettings st = small_settings();
  st.background = {0, 0, 0, 0};  // the image's alpha is what the volume covers
  for (int k = 0; k < 2; ++k)
    st.tfs.push_back({{{0.0f, {1, 0.8f, 0.6f, 0.04f}}, {1.0f, {0.3f, 0.6f, 1, 0.9f}}}});
  st.study_tf = st.tfs[0];
  auto d = Device::open();
  VolumeRenderer with_nan(d, sc.grid, sc.planar, 2), with_zero(d, zero.grid, zero.planar, 2);
  const int packet = d->info().type == "cpu" ? 16 : 0;
  for (Fusion f : {Fusion::PF_OPP, Fusion::PF_MPP, Fusion::PGF_OPP, Fusion::MF_OPP, Fusion::MF_MPP,
                   Fusion::SF_MPP, Fusion::CF_MPP})
    for (bool shade : {false, true}) {
      st.fusion = f;
      st.shading = shade;
      st.decision = f == Fusion::PGF_OPP ? Decision::MaxProperty : Decision::Proportional;
      SCOPED_TRACE(std::string(fusion_name(f)) + (shade ? " shaded" : ""));
      const Image want = render_reference(sc.grid, sc.planar, 2, st);
      for (int rays : {0, packet}) {
        RenderSettings run = st;
        run.packet = rays;
        const Image got = with_nan.render(run);
        EXPECT_EQ(with_nan.last_stats().packet, rays);
        for (float v : got.rgba) ASSERT_TRUE(std::isfinite(v)) << rays << " rays per item";
        expect_close(got, want);
        // The slab hides what lies behind it when it holds zeros; when it is NaN it is a gap.
        EXPECT_LT(centre_alpha(got), centre_alpha(with_zero.render(run)) - 0.01f);
      }
    }
  st.decision = Decision::MaxProperty;
  std::vector<float> all(sc.planar.size(), NAN);
  st.fusion = Fusion::PF_OPP;
  VolumeRenderer nothing(d, sc.grid, all, 2);
  for (int rays : {0, packet}) {
    st.packet = rays;
    const Image none = nothing.render(st);
    EXPECT_EQ(nothing.last_stats().packet, rays);
    for (float v : none.rgba) ASSERT_EQ(v, 0.0f) << "nothing but the transparent background";
    EXPECT_EQ(render_reference(sc.grid, all, 2, st).rgba, none.rgba);
  }
}

namespace {

// A ball of probability 1 (radius 6 voxels) in a corner of a 64^3 grid of zeros.
std::vector<float> corner_ball(const Grid& g) {
  std::vector<float> p(g.voxels(), 0.0f);
  for (int z = 0; z < 64; ++z)
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x) {
        const double r = std::hypot(x - 12.0, y - 14.0, z - 44.0);
        p[g.index(x, y, z)] = float(std::clamp(6.0 - r, 0.0, 1.0));
      }
  return p;
}

// The box of the pixels whose opacity passes 0.05: x0, y0, x1, y1 (x1 < x0 when none).
std::array<int, 4> silhouette(const Image& img) {
  std::array<int, 4> b = {img.width, img.height, -1, -1};
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (img.rgba[(size_t(y) * img.width + x) * 4 + 3] > 0.05f)
        b = {std::min(b[0], x), std::min(b[1], y), std::max(b[2], x), std::max(b[3], y)};
  return b;
}

}  // namespace

// The fitted camera frames the occupied bricks: a small ball in a corner of a large grid
// fills the frame, centred, where fitting the whole grid shows it small and off-centre; the
// reference fits it alike.
TEST(RenderCamera, FitsTheOccupiedRegion) {
  const Grid g = grid_of({64, 64, 64}, {1.0, 1.0, 1.0});
  const std::vector<float> p = corner_ball(g);
  auto device = Device::open();
  VolumeRenderer r(device, g, p, 1);
  RenderSettings st;
  st.width = st.height = 128;
  st.background = {0, 0, 0, 0};
  st.materials = {{{1, 0.8f, 0.6f}, 1.0f}};
  const auto sphere = r.occupied_sphere(st);
  ASSERT_TRUE(sphere.has_value());
  // The ball's centre (12, 14, 44) within a brick's width; its radius (6) within the brick
  // corners' reach (the occupied bricks span at most 8 + 3 voxels beyond it on each side).
  const double want[3] = {12, 14, 44};
  for (int a = 0; a < 3; ++a) EXPECT_NEAR((*sphere)[a], want[a], render_detail::kBrick);
  EXPECT_GE((*sphere)[3], 6.0);
  EXPECT_LE((*sphere)[3], std::sqrt(3.0) * (6 + render_detail::kBrick + 3));
  const auto fitted = silhouette(r.render(st));
  st.camera.fit = CameraFit::Grid;
  const auto whole = silhouette(r.render(st));
  const int wf = fitted[2] - fitted[0], ww = whole[2] - whole[0];
  std::printf("[ fit ] ball %d px wide fitted to the occupied bricks, %d px fitting the grid\n", wf,
              ww);
  // The fit reaches the occupied bricks' corners (the bricks with their apron: a 24-voxel
  // cube around the 13-voxel ball), against the grid's 110-voxel diagonal.
  EXPECT_GT(wf, 28);
  EXPECT_LT(ww, 20);
  EXPECT_GT(wf, 2 * ww);
  EXPECT_NEAR((fitted[0] + fitted[2]) / 2.0, 63.5, 20);
  EXPECT_NEAR((fitted[1] + fitted[3]) / 2.0, 63.5, 20);
  EXPECT_GT(std::fabs((whole[0] + whole[2]) / 2.0 - 63.5), 15) << "off-centre in the grid";
  // A given sphere frames what it says; the reference fits the occupied region as the
  // device.
  st.camera.fit = CameraFit::Sphere;
  st.camera.fit_sphere = *sphere;
  EXPECT_EQ(silhouette(r.render(st)), fitted);
  st.camera.fit = CameraFit::Occupied;
  st.width = 48;
  st.height = 40;
  expect_close(r.render(st), render_reference(g, p, 1, st));
}
