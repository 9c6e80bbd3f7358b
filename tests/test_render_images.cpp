// The ray caster's 3D-image sampling path (Sampling::Images, -D VF_IMAGES=1) against the
// buffer path: material and channel-fusion modes rendered both ways on the same renderer and
// compared under a declared tolerance; Auto's choice and the refusals of Images.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include "render_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/decision.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/render.hpp"

using namespace voxfuse;
using voxfuse::test::error_of;
using voxfuse::test::grid_of;
using voxfuse::test::small_view;

namespace {

RenderSettings small() {
  RenderSettings st = small_view(48, 40);
  st.materials = {{{1, 0.2f, 0.1f}, 0.3f}, {{0.1f, 0.9f, 0.2f}, 0.0f}, {{0.2f, 0.4f, 1}, 0.7f}};
  const std::array<float, 3> hue[3] = {{1, 0.3f, 0.1f}, {0.2f, 1, 0.3f}, {0.3f, 0.4f, 1}};
  for (int k = 0; k < 3; ++k)
    st.tfs.push_back({{{0.1f, {0, 0, 0, 0}},
                       {0.6f, {hue[k][0], hue[k][1], hue[k][2], 0.4f}},
                       {1.0f, {1, 1, 1, 0.8f}}}});
  st.study_tf = {{{0.0f, {0, 0, 0, 0}}, {0.8f, {1, 0.8f, 0.5f, 0.6f}}}};
  return st;
}

bool has_images(const Device& d) {
  return d.info().image_support;
}

// Declared images-vs-buffers tolerance. Both paths take the same corners and weights
// (positions clamped to [0, n-1], read at +0.5, the texel centres), so on a device that
// filters in float (PoCL's software images) they differ only by rounding: 1e-5 per channel
// on every pixel. GPU filtering hardware uses 8-bit weight fractions (about 1/256 of a
// voxel step), so there an interpolated value may be off by ~0.4% of the local jump and an
// OPP decision on a near tie may flip: the device-vs-reference tolerance
// (render_test_util.hpp) applies instead.
void expect_images_match(const Device& d, const Image& img, const Image& buf,
                         const std::string& what) {
  if (d.info().type != "cpu") {
    voxfuse::test::expect_close(img, buf);
    return;
  }
  ASSERT_EQ(img.rgba.size(), buf.rgba.size());
  double worst = 0, red = 0;
  for (size_t i = 0; i < img.rgba.size(); ++i) {
    ASSERT_FALSE(std::isnan(img.rgba[i])) << what << ": NaN at pixel " << i / 4;
    worst = std::max(worst, double(std::fabs(img.rgba[i] - buf.rgba[i])));
  }
  for (size_t i = 0; i < img.depth.size(); ++i) {
    ASSERT_FALSE(std::isnan(img.depth[i])) << what;
    if (std::isinf(buf.depth[i])) {
      EXPECT_TRUE(std::isinf(img.depth[i])) << what << ": depth at pixel " << i;
    } else {
      EXPECT_NEAR(img.depth[i], buf.depth[i], 1e-3 * std::fabs(buf.depth[i])) << what;
    }
  }
  EXPECT_LE(worst, 1e-5) << what;
  if (std::getenv("VOXFUSE_TEST_VERBOSE")) std::printf("%s: worst %.3g\n", what.c_str(), worst);
  // Something must be drawn for the comparison to mean anything (opaque black background:
  // the red channel shows it).
  for (size_t i = 0; i < buf.rgba.size(); i += 4) red = std::max(red, double(buf.rgba[i]));
  EXPECT_GT(red, 0.2) << what << ": the frame is empty";
}

}  // namespace

TEST(RenderImages, ImagesMatchBuffers) {
  auto dev = Device::open();
  if (!has_images(*dev)) GTEST_SKIP() << dev->describe() << " has no image support";
  const test::Blobs b = test::blob_scene(3, 7.5);
  VolumeRenderer r(dev, b.grid, b.planar, 3);
  struct Case {
    Fusion f;
    Decision d;
    ShadingModel m;
    const char* expr = nullptr;  // Decision::Expression (generated source before the kernel)
  };
  const Case cases[] = {
      {Fusion::Composed, Decision::MaxProperty, ShadingModel::Phong},
      {Fusion::GradientOpacity, Decision::MaxProperty, ShadingModel::Phong},
      {Fusion::ClassDecision, Decision::MaxProperty, ShadingModel::Hybrid},
      {Fusion::PF_OPP, Decision::MaxProperty, ShadingModel::Phong},
      {Fusion::PGF_MPP, Decision::Proportional, ShadingModel::Phong},
      {Fusion::MF_MPP, Decision::Proportional, ShadingModel::Phong},
      {Fusion::SF_MPP, Decision::Proportional, ShadingModel::EmissionAbsorption},
      {Fusion::CF_OPP, Decision::MaxProperty, ShadingModel::Phong},
      {Fusion::PGF_OPP, Decision::Expression, ShadingModel::Phong,
       "g1 > 0.05 ? 1 : (p2 > 0.3 ? 2 : 3)"},
  };
  for (const Case& c : cases)
    for (bool skip : {true, false}) {
      RenderSettings st = small();
      st.fusion = c.f;
      st.decision = c.d;
      st.model = c.m;
      st.skip_empty = skip;
      if (c.expr) st.expression = parse_decision_expression(c.expr, 3, false);
      const std::string what = std::string(fusion_name(c.f)) + " " + shading_model_name(c.m) +
                               (c.expr ? " expression" : "") +
                               (skip ? " skipping" : " no skipping");
      st.sampling = Sampling::Buffers;
      const Image buf = r.render(st);
      EXPECT_FALSE(r.last_stats().images) << what;
      const long long buf_samples = r.last_stats().samples;
      st.sampling = Sampling::Images;
      const Image img = r.render(st);
      EXPECT_TRUE(r.last_stats().images) << what;
      if (dev->info().type == "cpu") {
        EXPECT_EQ(r.last_stats().samples, buf_samples) << what;
      }
      expect_images_match(*dev, img, buf, what);
    }
  // Per-material surface coefficients (-D VF_SURFACES=1) read the same slots from images.
  RenderSettings st = small();
  st.fusion = Fusion::MF_MPP;
  st.decision = Decision::Proportional;
  st.surfaces = {{0.05f, 0.9f, 0.0f, 4}, {0.4f, 0.3f, 0.9f, 60}, {0.1f, 0.5f, 0.8f, 7}};
  st.sampling = Sampling::Buffers;
  const Image buf = r.render(st);
  st.sampling = Sampling::Images;
  const Image img = r.render(st);
  EXPECT_TRUE(r.last_stats().images);
  expect_images_match(*dev, img, buf, "MF-MPP per-material surfaces");
}

TEST(RenderImages, GradientImagesFollowTheMaterials) {
  // The density gradient depends on the material opacities: changing them recomputes the
  // gradient volumes, and the images must be copied again.
  auto dev = Device::open();
  if (!has_images(*dev)) GTEST_SKIP() << dev->describe() << " has no image support";
  const test::Blobs b = test::blob_scene(3, 7.5);
  VolumeRenderer r(dev, b.grid, b.planar, 3);
  RenderSettings st = small();
  st.sampling = Sampling::Images;
  r.render(st);
  st.materials[1].opacity = 0.5f;
  st.materials[2].opacity = 0.1f;
  const Image img = r.render(st);
  st.sampling = Sampling::Buffers;
  const Image buf = r.render(st);
  expect_images_match(*dev, img, buf, "composed after new opacities");
}

TEST(RenderImages, AutoPicksBuffersOnCpuDevices) {
  auto dev = Device::open();
  const test::Blobs b = test::blob_scene(3, 7.5);
  VolumeRenderer r(dev, b.grid, b.planar, 3);
  RenderSettings st = small();
  EXPECT_EQ(st.sampling, Sampling::Auto);
  r.render(st);
  const bool gpu = dev->info().type == "gpu" || dev->info().type == "accelerator";
  EXPECT_EQ(r.last_stats().images, gpu && has_images(*dev)) << dev->describe();
  // Variants that read the buffers directly take buffers under Auto on any device.
  st.gradient_on_the_fly = true;
  r.render(st);
  EXPECT_FALSE(r.last_stats().images);
}

TEST(RenderImages, ImagesRefuseWhatTheyCannotSample) {
  auto dev = Device::open();
  const test::Blobs b = test::blob_scene(3, 7.5);
  VolumeRenderer r(dev, b.grid, b.planar, 3);
  RenderSettings st = small();
  st.sampling = Sampling::Images;
  st.gradient_on_the_fly = true;
  EXPECT_NE(error_of([&] { r.render(st); }).find("gradients on the fly sample buffers"),
            std::string::npos);
  st.gradient_on_the_fly = false;
  st.fusion = Fusion::Iso;
  st.materials = phantom_surface_materials();
  st.materials.resize(3);
  EXPECT_NE(error_of([&] { r.render(st); }).find("the iso mode samples buffers"),
            std::string::npos);
  if (!has_images(*dev)) {
    st.fusion = Fusion::Composed;
    st.materials = small().materials;
    EXPECT_NE(error_of([&] { r.render(st); }).find("has no image support"), std::string::npos);
  }
}

TEST(RenderImages, ParseSampling) {
  EXPECT_EQ(parse_sampling("auto"), Sampling::Auto);
  EXPECT_EQ(parse_sampling("Buffers"), Sampling::Buffers);
  EXPECT_EQ(parse_sampling("images"), Sampling::Images);
  EXPECT_NE(error_of([] { parse_sampling("textures"); }).find("expected auto, buffers or images"),
            std::string::npos);
}

TEST(RenderImages, CommandLineTakesTheSamplingFlag) {
  const std::string dir = test::scratch_dir();
  const std::string cli = VOXFUSE_CLI;
  ASSERT_EQ(
      std::system((cli + " phantom -q --dims 40 36 48 -o " + dir + "/ph > /dev/null").c_str()), 0);
  const std::string render = cli + " render -q --size 48 40 --probs " + dir + "/ph";
  ASSERT_EQ(std::system(
                (render + " --sampling buffers -o " + dir + "/b.exr > " + dir + "/b.txt").c_str()),
            0);
  EXPECT_NE(
      std::system((render + " --sampling textures -o " + dir + "/x.png 2> /dev/null").c_str()), 0);
  auto dev = Device::open();
  if (!has_images(*dev)) GTEST_SKIP() << dev->describe() << " has no image support";
  ASSERT_EQ(
      std::system((render + " --sampling images -o " + dir + "/i.exr > " + dir + "/i.txt").c_str()),
      0);
  const auto text = [](const std::string& f) {
    std::ifstream in(f);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_NE(text(dir + "/i.txt").find(", 3D images)"), std::string::npos) << text(dir + "/i.txt");
  EXPECT_EQ(text(dir + "/b.txt").find("3D images"), std::string::npos) << text(dir + "/b.txt");
  expect_images_match(*dev, read_image(dir + "/i.exr"), read_image(dir + "/b.exr"), "CLI composed");
}
