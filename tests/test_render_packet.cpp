// Ray packets (kernels/raycast_packet.cl) against the scalar reference and the one-ray kernel
// (kernels/raycast.cl), and which pipelines they serve: one channel through its table, and
// the first paper's material modes and iso-surfaces.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <string>

#include "render_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/decision.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/study.hpp"

using namespace voxfuse;
using voxfuse::test::expect_close;
using voxfuse::test::small_view;

namespace {

// The single-volume scene of the packet kernel: one blob (values in [0, 1]) through a ramp.
RenderSettings one_volume(float scale = 1) {
  RenderSettings st = small_view();
  st.fusion = Fusion::PF_OPP;
  st.tfs = {{{{0.1f * scale, {0, 0, 0, 0}},
              {0.5f * scale, {1, 0.4f, 0.2f, 0.3f}},
              {1.0f * scale, {1, 1, 0.9f, 0.9f}}}}};
  return st;
}

// The phantom blobs' four materials: reds that sum past 1 where the blobs overlap (the clamp
// of Eq. 7 shows), one transparent.
std::vector<Material> overlapping_materials() {
  return {
      {{1, 0.4f, 0.2f}, 0.5f}, {{0.2f, 1, 0.3f}, 0.0f}, {{1, 0.4f, 1}, 0.8f}, {{1, 1, 1}, 0.3f}};
}

// The blobs' materials under `f`, lit or not, with or without empty-space skipping, in
// perspective or (with a second, coloured light) orthographic.
RenderSettings material_view(Fusion f, bool shade, bool skip, bool ortho) {
  RenderSettings st = small_view(37, 29);
  st.fusion = f;
  st.materials = overlapping_materials();
  st.shading = shade;
  st.skip_empty = skip;
  st.camera.orthographic = ortho;
  if (ortho) st.lights = {Light{}, Light{{0.3f, -0.8f, -0.5f}, {0.6f, 0.5f, 0.4f}}};
  return st;
}

std::vector<float> scaled(std::vector<float> v, float s) {
  for (float& x : v) x *= s;
  return v;
}

// The three blob channels' view: each channel through its own table (different ranges and
// ramps), the study's own table for PF-MPP and P&GF-MPP.
RenderSettings three_channel_view() {
  RenderSettings st = small_view(37, 29);
  const std::array<float, 3> hue[3] = {{1, 0.3f, 0.1f}, {0.2f, 1, 0.3f}, {0.3f, 0.4f, 1}};
  for (int k = 0; k < 3; ++k)
    st.tfs.push_back({{{0.05f + 0.1f * k, {0, 0, 0, 0}},
                       {0.5f, {hue[k][0], hue[k][1], hue[k][2], 0.2f + 0.2f * k}},
                       {1.0f - 0.1f * k, {1, 1, 1, 0.8f}}}});
  st.study_tf = {{{0.1f, {0, 0, 0, 0}}, {0.6f, {0.9f, 0.6f, 0.2f, 0.5f}}}};
  return st;
}

// The three-channel view under method f with a user decision: a range table (JSON) or an
// expression, over what f's decision reads.
RenderSettings user_decision(Fusion f, bool expression, const char* text, bool shade) {
  RenderSettings st = three_channel_view();
  st.fusion = f;
  if (expression) {
    st.decision = Decision::Expression;
    st.expression = parse_decision_expression(text, 3, is_mpp(f), decision_inputs(f));
  } else {
    st.decision = Decision::Ranges;
    st.ranges = parse_range_table(text, 3, is_mpp(f), decision_inputs(f), "test");
  }
  st.shading = shade;
  return st;
}

// The packet image, its counts and depth against the one-ray kernel's and the reference's.
void expect_packet_matches(VolumeRenderer& r, const test::Blobs& sc, RenderSettings st,
                           int packet) {
  st.packet = 0;
  const Image one = r.render(st);
  const long long one_samples = r.last_stats().samples;
  ASSERT_EQ(r.last_stats().packet, 0);
  st.packet = packet;
  const Image pk = r.render(st);
  ASSERT_EQ(r.last_stats().packet, packet);
  // The same segments, skips and terminations: the same samples and first-opaque depths.
  EXPECT_EQ(r.last_stats().samples, one_samples);
  size_t depth_off = 0;
  for (size_t i = 0; i < pk.depth.size(); ++i)
    if (!(pk.depth[i] == one.depth[i] || std::fabs(pk.depth[i] - one.depth[i]) < 1e-4f))
      ++depth_off;
  EXPECT_EQ(depth_off, 0u);
  // Unlit, the operations are raycast_render's, fused where its are: the same image to a few
  // float ulps (seen: identical on SRI24 T1, at most 1.8e-7 on the rotated blob grids). The
  // gradient-weighted opacity reads |G| through blends in another order.
  if (!st.shading && st.fusion != Fusion::GradientOpacity) {
    EXPECT_LE(test::max_diff(pk, one), 1e-6);
  }
  expect_close(pk, one);
  expect_close(pk, render_reference(sc.grid, sc.planar, sc.K, st));
}

}  // namespace

TEST(RenderPacket, MatchesOneRayKernelAndReference) {
  const test::Blobs sc = test::blob_scene(1, 7.5);  // reaches the faces: clamped borders
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 1);
  for (int packet : {16, 8})
    for (bool shade : {true, false})
      for (bool ortho : {false, true})
        for (bool skip : {true, false}) {
          RenderSettings st = one_volume();
          st.width = 37;  // not a multiple of the 4x4 / 4x2 tiles
          st.height = 29;
          st.shading = shade;
          st.camera.orthographic = ortho;
          st.skip_empty = skip;
          if (ortho) {  // two lights, one from behind, and a whole shininess not 2^k
            st.lights = {Light{}, Light{{0.3f, -0.8f, -0.5f}, {0.6f, 0.5f, 0.4f}}};
            st.shininess = 13;
          } else {
            st.shininess = 7.5f;  // not whole: exp2(s log2 x)
          }
          SCOPED_TRACE("packet " + std::to_string(packet) + " shading " + std::to_string(shade) +
                       " ortho " + std::to_string(ortho) + " skip " + std::to_string(skip));
          expect_packet_matches(r, sc, st, packet);
        }
}

TEST(RenderPacket, TinyAndOddImagesMatch) {
  // Images smaller than one packet or one work group, and odd sizes: lanes outside the image
  // march nothing and write nothing. The camera looks at the blob's centre (voxel 6, 7, 7),
  // so that the rays of even the smallest images meet it (the orbit view's 1x1 and 3x2 rays
  // missed it, and two background images compared proved nothing).
  const test::Blobs sc = test::blob_scene(1);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 1);
  const std::array<double, 3> blob = sc.grid.world(6, 7, 7);
  for (const auto& wh : {std::array<int, 2>{1, 1}, {3, 2}, {5, 17}, {65, 3}})
    for (int packet : {16, 8}) {
      RenderSettings st = one_volume();
      st.camera.look_at = true;
      st.camera.target = blob;
      st.camera.eye = {blob[0] + 25, blob[1] - 35, blob[2] + 18};
      st.width = wh[0];
      st.height = wh[1];
      SCOPED_TRACE(std::to_string(wh[0]) + "x" + std::to_string(wh[1]) + " packet " +
                   std::to_string(packet));
      expect_packet_matches(r, sc, st, packet);
    }
}

TEST(RenderPacket, MaterialModesMatchOneRayKernelAndReference) {
  // The first paper's three modes over four materials, one of them transparent (no slot),
  // lit by the density's gradient: composed (Eq. 7), gradient-weighted opacity (Eqs. 8-9)
  // and class decision (Eq. 6; with skipping its p = 0 over empty bricks).
  const test::Blobs sc = test::blob_scene(4, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 4);
  for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision})
    for (bool shade : {true, false})
      for (bool skip : {true, false})
        for (bool ortho : {false, true}) {
          const RenderSettings st = material_view(f, shade, skip, ortho);
          SCOPED_TRACE(std::string(fusion_name(f)) + " shading " + std::to_string(shade) +
                       " skip " + std::to_string(skip) + " ortho " + std::to_string(ortho));
          expect_packet_matches(r, sc, st, 16);
        }
  // Per-material surfaces, per lane: composed and gradient-weighted mix the materials'
  // coefficients by proportional weights of the probabilities (shininess not whole), the
  // class decision takes its material's.
  for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision}) {
    RenderSettings st = small_view(37, 29);
    st.fusion = f;
    st.materials = {{{1, 0.4f, 0.2f}, 0.5f},
                    {{0.2f, 1, 0.3f}, 0.4f},
                    {{0.3f, 0.4f, 1}, 0.8f},
                    {{1, 1, 1}, 0.3f}};
    st.surfaces = {Surface{0.1f, 0.6f, 0.8f, 30}, Surface{0.3f, 0.5f, 0.2f, 5},
                   Surface{0.05f, 0.9f, 0.0f, 12}, Surface{0.2f, 0.7f, 0.6f, 3.5f}};
    SCOPED_TRACE(std::string(fusion_name(f)) + " per-material surfaces");
    expect_packet_matches(r, sc, st, 16);
    RenderSettings one = st;
    one.surfaces.clear();
    EXPECT_GT(test::max_diff(r.render(st), r.render(one)), 0.01) << "the surfaces matter";
  }
}

TEST(RenderPacket, IsoSurfacesMatchOneRayKernelAndReference) {
  // The iso mode over four materials, one transparent: the packets find the crossings and
  // common/iso.h refines, shades and composites each lane's; after an empty brick a lane
  // reads the sample before again, as the one-ray march does. Per-material surfaces with a
  // shininess not whole, a point light with attenuation, depth cueing; two iso levels.
  const test::Blobs sc = test::blob_scene(4, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 4);
  for (float iso : {0.5f, 0.3f})
    for (bool shade : {true, false})
      for (bool skip : {true, false})
        for (bool ortho : {false, true}) {
          RenderSettings st = material_view(Fusion::Iso, shade, skip, ortho);
          st.iso = iso;
          SCOPED_TRACE("iso " + std::to_string(iso) + " shading " + std::to_string(shade) +
                       " skip " + std::to_string(skip) + " ortho " + std::to_string(ortho));
          for (int packet : {16, 8}) expect_packet_matches(r, sc, st, packet);
        }
  RenderSettings st = small_view(37, 29);
  st.fusion = Fusion::Iso;
  st.materials = {
      {{1, 0.4f, 0.2f}, 0.5f}, {{0.2f, 1, 0.3f}, 0.4f}, {{0.3f, 0.4f, 1}, 0.8f}, {{1, 1, 1}, 0.3f}};
  const Image plain = r.render(st);
  st.surfaces = {Surface{0.1f, 0.6f, 0.8f, 30}, Surface{0.3f, 0.5f, 0.2f, 5},
                 Surface{0.05f, 0.9f, 0.0f, 12}, Surface{0.2f, 0.7f, 0.6f, 3.5f}};
  Light lamp;
  lamp.point = true;
  lamp.position = {40, 30, -20};
  st.lights = {lamp};
  st.attenuation = {1, 0.02f, 0.001f};
  st.depth_cue = 0.6f;
  st.background = {0.2f, 0.3f, 0.4f, 1};
  SCOPED_TRACE("per-material surfaces, point light, attenuation, depth cue");
  expect_packet_matches(r, sc, st, 16);
  EXPECT_GT(test::max_diff(r.render(st), plain), 0.05) << "the surfaces and lights matter";
}

TEST(RenderPacket, GradientsOnTheFlyMatchOneRayKernelAndReference) {
  // Gradients from the neighbours at each visible sample (common/gradient.h, lane by lane)
  // instead of the precomputed volumes: every method of the stencil on one channel, the
  // density of the three material modes, three channels' own gradients in an OPP table, an
  // MPP mix and P&GF (which reads every channel's |g|), and the norm's one gradient.
  auto lit = [](RenderSettings st) {
    st.gradient_on_the_fly = true;
    st.lights = {Light{}, Light{{0.3f, -0.8f, -0.5f}, {0.6f, 0.5f, 0.4f}}};
    return st;
  };
  const test::Blobs one = test::blob_scene(1, 7.5), four = test::blob_scene(4, 7.5),
                    three = test::blob_scene(3, 7.5);
  VolumeRenderer r1(Device::open(), one.grid, one.planar, 1);
  for (GradientMethod m : {GradientMethod::Sobel, GradientMethod::Central, GradientMethod::Forward,
                           GradientMethod::Backward}) {
    RenderSettings st = lit(one_volume());
    st.gradient = m;
    SCOPED_TRACE(std::string("one channel, ") + gradient_method_name(m));
    expect_packet_matches(r1, one, st, 16);
    RenderSettings flat = st;
    flat.shading = false;
    EXPECT_GT(test::max_diff(r1.render(st), r1.render(flat)), 0.05) << "the gradients light it";
  }
  VolumeRenderer r4(Device::open(), four.grid, four.planar, 4);
  for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision}) {
    RenderSettings st = lit(small_view(37, 29));
    st.fusion = f;
    st.materials = overlapping_materials();
    SCOPED_TRACE(std::string(fusion_name(f)) + " on the fly");
    expect_packet_matches(r4, four, st, 16);
  }
  VolumeRenderer r3(Device::open(), three.grid, three.planar, 3);
  for (Fusion f : {Fusion::PF_OPP, Fusion::PF_MPP, Fusion::PGF_OPP, Fusion::SF_MPP})
    for (bool norm : {false, true}) {
      if (norm && f == Fusion::PGF_OPP) continue;  // P&GF compares the channels' own |g|
      RenderSettings st = lit(three_channel_view());
      st.fusion = f;
      st.decision = Decision::Proportional;
      st.gradient_of_norm = norm;
      SCOPED_TRACE(std::string(fusion_name(f)) + (norm ? " norm's gradient" : "") + " on the fly");
      expect_packet_matches(r3, three, st, 16);
    }
}

TEST(RenderPacket, ClassDecisionAcrossEmptyBricksAndTies) {
  // Small blobs in a larger grid, so rays skip empty bricks between them (after a skip the
  // sample before counts as p = 0); volumes 0 and 1 equal, so dp/dt ties and the first
  // material must win, as in vf_argmax.
  test::Blobs sc{test::grid_of({48, 40, 32}, {1, 1, 1.2}), {}, 3};
  const int64_t G = sc.grid.voxels();
  sc.planar.assign(G * 3, 0.0f);
  for (int z = 0; z < 32; ++z)
    for (int y = 0; y < 40; ++y)
      for (int x = 0; x < 48; ++x) {
        const auto blob = [&](double cx, double cy, double cz, double r) {
          const double d =
              std::sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz));
          return float(std::clamp(r - d, 0.0, 1.0));
        };
        const int64_t i = sc.grid.index(x, y, z);
        sc.planar[i] = sc.planar[G + i] = blob(14, 14, 12, 5) + blob(36, 28, 20, 4);
        sc.planar[2 * G + i] = blob(30, 12, 14, 5);
      }
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  for (bool shade : {true, false}) {
    RenderSettings st = small_view(48, 40);
    st.fusion = Fusion::ClassDecision;
    st.materials = {{{1, 0.2f, 0.1f}, 0.9f}, {{0.1f, 0.3f, 1}, 0.9f}, {{0.2f, 1, 0.2f}, 0.7f}};
    st.shading = shade;
    SCOPED_TRACE("shading " + std::to_string(shade));
    expect_packet_matches(r, sc, st, 16);
  }
}

TEST(RenderPacket, ThreeChannelOppMatchesOneRayKernelAndReference) {
  // PF-OPP (the largest value's channel, or a fixed one) and MF-OPP (the most opaque
  // material's, or a fixed one), each
  // channel through its own table and lit by its own gradient; ties go to the first.
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  for (Fusion f : {Fusion::PF_OPP, Fusion::MF_OPP})
    for (Decision d : {Decision::MaxProperty, Decision::Proportional, Decision::Fixed})
      for (bool shade : {true, false})
        for (bool skip : {true, false}) {
          RenderSettings st = three_channel_view();
          st.fusion = f;
          st.decision = d;
          st.fixed_index = 2;
          st.shading = shade;
          st.skip_empty = skip;
          SCOPED_TRACE(std::string(fusion_name(f)) + " " + decision_name(d) + " shading " +
                       std::to_string(shade) + " skip " + std::to_string(skip));
          expect_packet_matches(r, sc, st, 16);
          // Outside the blobs every value is 0, a tie that PF-OPP must give to channel 0,
          // transparent there, not to channel 2, whose table is opaque at 0.
          st.tfs[2].points.front().rgba[3] = 0.3f;
          expect_packet_matches(r, sc, st, 16);
        }
}

TEST(RenderPacket, ThreeChannelMppMatchesOneRayKernelAndReference) {
  // The MPP methods (common/packet_mix.h), CF-OPP and P&GF-OPP, under max, proportional and
  // fixed weights (the OPP methods: a fixed slot), unlit and lit by each channel's gradient
  // (MF-MPP, PF-MPP and P&GF-MPP: the mixed one).
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  for (Fusion f : {Fusion::PF_MPP, Fusion::PGF_MPP, Fusion::MF_MPP, Fusion::SF_MPP, Fusion::CF_MPP,
                   Fusion::CF_OPP, Fusion::PGF_OPP})
    for (Decision d : {Decision::MaxProperty, Decision::Proportional, Decision::Fixed})
      for (bool shade : {true, false}) {
        RenderSettings st = three_channel_view();
        st.fusion = f;
        st.decision = d;
        st.weights = {0.5f, 0.2f, 0.3f};
        st.fixed_index = 1;  // the OPP methods' fixed slot
        st.shading = shade;
        SCOPED_TRACE(std::string(fusion_name(f)) + " " + decision_name(d) + " shading " +
                     std::to_string(shade));
        expect_packet_matches(r, sc, st, 16);
      }
}

// The shading variants of the packet kernel: the models other than Phong, point lights,
// attenuation and depth cueing, alone and together (common/phong_ops.h's vf_shade_sample, the
// one-ray kernel's and the reference's code).
namespace {
struct ShadingVariant {
  const char* name;
  ShadingModel model;
  bool shade, point;
  std::array<float, 3> atten;
  float cue;
};
const ShadingVariant kShadingVariants[] = {
    {"depth cue", ShadingModel::Phong, true, false, {0, 0, 0}, 0.6f},
    {"unlit, depth cue", ShadingModel::Phong, false, false, {0, 0, 0}, 0.6f},
    {"point light", ShadingModel::Phong, true, true, {0, 0, 0}, 0},
    {"attenuation", ShadingModel::Phong, true, false, {1, 0.01f, 0.0002f}, 0},
    {"point light, attenuation, depth cue",
     ShadingModel::Phong,
     true,
     true,
     {0.5f, 0.02f, 0},
     0.4f},
    {"emission only", ShadingModel::EmissionOnly, true, false, {0, 0, 0}, 0},
    {"emission only, depth cue", ShadingModel::EmissionOnly, true, false, {0, 0, 0}, 0.5f},
    {"hybrid", ShadingModel::Hybrid, true, false, {0, 0, 0}, 0},
    {"hybrid, point light, depth cue", ShadingModel::Hybrid, true, true, {0, 0, 0}, 0.5f},
};
void apply(const ShadingVariant& v, RenderSettings& st) {
  st.model = v.model;
  st.shading = v.shade;
  st.depth_cue = v.cue;
  if (v.atten[0] > 0) st.attenuation = v.atten;
  // A point light near the volume (camera frame) beside a directional one.
  if (v.point) st.lights = {Light{{0, 0, 1}, {0.9f, 0.8f, 0.7f}, true, {4, -3, 12}}, Light{}};
  st.hybrid_gradient = 0.05f;
}
}  // namespace

TEST(RenderPacket, ShadingModelsAndLightsMatchOneRayKernelAndReference) {
  const test::Blobs sc = test::blob_scene(1, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 1);
  for (const ShadingVariant& v : kShadingVariants)
    for (int packet : {16, 8}) {
      RenderSettings st = one_volume();
      st.width = 37;
      st.height = 29;
      apply(v, st);
      SCOPED_TRACE(std::string(v.name) + " packet " + std::to_string(packet));
      expect_packet_matches(r, sc, st, packet);
    }
}

TEST(RenderPacket, ShadingModelsAndLightsOfMaterialsAndMethodsMatch) {
  // The first paper's modes and the channel methods, each shading where its pipeline does:
  // the table's chosen channel, the mixes (one shade of the mix, or one per channel).
  const test::Blobs mat = test::blob_scene(4, 7.5), ch = test::blob_scene(3, 7.5);
  VolumeRenderer rm(Device::open(), mat.grid, mat.planar, 4),
      rc(Device::open(), ch.grid, ch.planar, 3);
  // The combined variants (each model, each extra), unlit with depth cue among them.
  for (int i : {1, 4, 6, 8}) {
    const ShadingVariant& v = kShadingVariants[i];
    for (Fusion f : {Fusion::Composed, Fusion::GradientOpacity, Fusion::ClassDecision}) {
      RenderSettings st = small_view(37, 29);
      st.fusion = f;
      st.materials = overlapping_materials();
      apply(v, st);
      SCOPED_TRACE(std::string(fusion_name(f)) + " " + v.name);
      expect_packet_matches(rm, mat, st, 16);
    }
    for (Fusion f :
         {Fusion::PF_OPP, Fusion::MF_MPP, Fusion::SF_MPP, Fusion::CF_MPP, Fusion::PGF_OPP}) {
      RenderSettings st = three_channel_view();
      st.fusion = f;
      st.decision = Decision::Proportional;
      apply(v, st);
      SCOPED_TRACE(std::string(fusion_name(f)) + " " + v.name);
      expect_packet_matches(rc, ch, st, 16);
    }
  }
}

TEST(RenderPacket, PerChannelSurfacesOfEveryMethodMatch) {
  // Each channel's own coefficients: SF-MPP and CF-MPP shade channel k with slot k's (the same
  // for every lane), the OPP methods with the chosen slot's and PF-, P&GF- and MF-MPP with
  // the weights' mix (both per lane): ka, kd, ks and shininess differ per volume (shininess
  // whole, not 2^k, and not whole, so mixes are not whole either), Phong with two lights
  // and hybrid with a point light and depth cueing; SF-MPP and CF-MPP under max, proportional
  // and fixed weights, 16 and 8 rays per packet, the others (per-lane coefficients) under
  // max (OPP) or proportional weights (MPP: mixed coefficients), 16 rays.
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  for (Fusion f : {Fusion::PF_OPP, Fusion::PF_MPP, Fusion::PGF_OPP, Fusion::PGF_MPP, Fusion::MF_OPP,
                   Fusion::MF_MPP, Fusion::SF_MPP, Fusion::CF_OPP, Fusion::CF_MPP}) {
    const bool own = f == Fusion::SF_MPP || f == Fusion::CF_MPP;  // slot k's, every lane
    const std::vector<Decision> decisions =
        own ? std::vector<Decision>{Decision::MaxProperty, Decision::Proportional, Decision::Fixed}
            : std::vector<Decision>{is_mpp(f) ? Decision::Proportional : Decision::MaxProperty};
    for (Decision d : decisions)
      for (int v : {0, 8})
        for (int packet : own ? std::vector<int>{16, 8} : std::vector<int>{16}) {
          RenderSettings st = three_channel_view();
          st.fusion = f;
          st.decision = d;
          st.weights = {0.5f, 0.2f, 0.3f};
          if (v == 0)
            st.lights = {Light{}, Light{{0.3f, -0.8f, -0.5f}, {0.6f, 0.5f, 0.4f}}};
          else
            apply(kShadingVariants[v], st);
          st.surfaces = {Surface{0.2f, 0.6f, 0.4f, 20}, Surface{0.05f, 0.9f, 0.7f, 13},
                         Surface{0.3f, 0.5f, 0.9f, 7.5f}};
          SCOPED_TRACE(std::string(fusion_name(f)) + " " + decision_name(d) + " " +
                       (v == 0 ? "two lights" : kShadingVariants[v].name) + " packet " +
                       std::to_string(packet));
          expect_packet_matches(r, sc, st, packet);
          if (packet == 16 && v == 0) {
            RenderSettings one = st;
            one.surfaces.clear();
            EXPECT_GT(test::max_diff(r.render(st), r.render(one)), 0.01) << "the surfaces matter";
          }
        }
  }
}

TEST(RenderPacket, OneSlotMethodsAndDecisionsAreTheSame) {
  // With one slot MF-OPP and CF-OPP reduce to PF-OPP, and proportional to max.
  const test::Blobs sc = test::blob_scene(1);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 1);
  for (Fusion f : {Fusion::MF_OPP, Fusion::CF_OPP, Fusion::PF_OPP})
    for (Decision d : {Decision::MaxProperty, Decision::Proportional}) {
      RenderSettings st = one_volume();
      st.fusion = f;
      st.decision = d;
      SCOPED_TRACE(std::string(fusion_name(f)) + " " + decision_name(d));
      expect_packet_matches(r, sc, st, 16);
    }
}

TEST(RenderPacket, LargeAndSmallGradientsShadeAsTheReference) {
  // Gradients of values scaled by 1e8 and 1e-7 (past half precision's range either way, so a
  // reduced-precision gradient read would show): the packets shade as the reference does.
  const test::Blobs sc = test::blob_scene(1);
  for (float s : {1e8f, 1e-7f}) {
    test::Blobs big = sc;
    big.planar = scaled(sc.planar, s);
    VolumeRenderer r(Device::open(), big.grid, big.planar, 1);
    RenderSettings st = one_volume(s);
    st.ks = 0.6f;  // a strong highlight, where a wrong normal shows most
    SCOPED_TRACE("scale " + std::to_string(s));
    expect_packet_matches(r, big, st, 16);
  }
}

TEST(RenderPacket, ServesOnlyItsPipeline) {
  auto device = Device::open();
  const test::Blobs sc = test::blob_scene(1), three = test::blob_scene(3);
  VolumeRenderer one(device, sc.grid, sc.planar, 1), multi(device, three.grid, three.planar, 3);
  const int automatic = device->info().type == "cpu" ? 16 : 0;
  RenderSettings st = one_volume();
  one.render(st);
  EXPECT_EQ(one.last_stats().packet, automatic) << "auto: 16 on a CPU, none elsewhere";
  st.packet = 0;
  one.render(st);
  EXPECT_EQ(one.last_stats().packet, 0);
  // What the packet kernel does not do goes to raycast_render, even when asked for packets.
  const auto expect_one_ray = [&](VolumeRenderer& r, RenderSettings s, const char* what) {
    s.packet = 16;
    r.render(s);
    EXPECT_EQ(r.last_stats().packet, 0) << what;
  };
  // Every shading model and Phong's extras are the packet kernel's too.
  const auto expect_packets = [&](VolumeRenderer& r, RenderSettings s, const char* what) {
    s.packet = 16;
    r.render(s);
    EXPECT_EQ(r.last_stats().packet, 16) << what;
  };
  RenderSettings s = one_volume();
  s.lights = {Light{{0, 0, 1}, {1, 1, 1}, true, {0, 0, 10}}};
  expect_packets(one, s, "point light");
  s = one_volume();
  s.attenuation = {1, 0.01f, 0};
  expect_packets(one, s, "attenuation");
  s = one_volume();
  s.depth_cue = 0.5f;
  expect_packets(one, s, "depth cueing");
  s = one_volume();
  s.model = ShadingModel::EmissionOnly;
  expect_packets(one, s, "emission only");
  s = one_volume();
  s.model = ShadingModel::Hybrid;
  expect_packets(one, s, "hybrid");
  s = one_volume();
  s.gradient_on_the_fly = true;
  expect_packets(one, s, "gradients on the fly");
  s = one_volume();
  s.fusion = Fusion::Iso;
  s.materials = {{{1, 0.5f, 0.2f}, 0.5f}};
  expect_packets(one, s, "iso-surfaces");
  s = one_volume();
  s.decision = Decision::Expression;
  s.expression = parse_decision_expression("p1 > 0.5 ? 1 : 1", 1, false);
  expect_packets(one, s, "expression");
  // Three channels: every method on packets under max / proportional (MPP: fixed weights
  // too), a gradient per channel, the cluster's one surface.
  s = one_volume();
  s.tfs = {s.tfs[0], s.tfs[0], s.tfs[0]};
  s.study_tf = s.tfs[0];
  for (Fusion f : {Fusion::PF_OPP, Fusion::PF_MPP, Fusion::PGF_OPP, Fusion::PGF_MPP, Fusion::MF_OPP,
                   Fusion::MF_MPP, Fusion::SF_MPP, Fusion::CF_OPP, Fusion::CF_MPP}) {
    s.fusion = f;
    s.packet = 16;
    multi.render(s);
    EXPECT_EQ(multi.last_stats().packet, 16) << fusion_name(f) << " on packets";
  }
  // Per-slot surfaces: SF-MPP and CF-MPP shade each channel with its own, the others take
  // them per lane.
  s.surfaces = {Surface{0.1f, 0.6f, 0.3f, 8}, Surface{}, Surface{}};
  for (Fusion f : {Fusion::PF_OPP, Fusion::PF_MPP, Fusion::PGF_OPP, Fusion::PGF_MPP, Fusion::MF_OPP,
                   Fusion::MF_MPP, Fusion::SF_MPP, Fusion::CF_OPP, Fusion::CF_MPP}) {
    s.fusion = f;
    expect_packets(multi, s, fusion_name(f));
  }
  s.fusion = Fusion::MF_MPP;
  s.surfaces.clear();
  s.decision = Decision::Expression;
  s.expression = parse_decision_expression("a1, a2, a3", 3, true, decision_inputs(Fusion::MF_MPP));
  expect_packets(multi, s, "an MPP expression");
  s.expression =
      parse_decision_expression("red1, a2, a3", 3, true, decision_inputs(Fusion::MF_MPP));
  expect_packets(multi, s, "an expression reading a material's colour");
  s.fusion = Fusion::CF_MPP;
  s.expression =
      parse_decision_expression("red1, a2, a3", 3, true, decision_inputs(Fusion::CF_MPP));
  expect_packets(multi, s, "an MPP expression reading a shaded colour");
  s.fusion = Fusion::PF_OPP;
  s.decision = Decision::Fixed;
  s.fixed_index = 1;
  multi.render(s);
  EXPECT_EQ(multi.last_stats().packet, 16) << "a fixed slot on packets";
  s.decision = Decision::Ranges;
  s.ranges =
      parse_range_table(R"({"ranges": [{"when": {"p1": [0.5, null]}, "select": 2}], "default": 1})",
                        3, false, decision_inputs(Fusion::PF_OPP), "test");
  expect_packets(multi, s, "a range table");
  s.fusion = Fusion::MF_OPP;
  s.ranges = parse_range_table(
      R"({"ranges": [{"when": {"red1": [0.5, null]}, "select": 2}], "default": 1})", 3, false,
      decision_inputs(Fusion::MF_OPP), "test");
  expect_packets(multi, s, "a range table reading a material's colour");
  s.fusion = Fusion::CF_OPP;
  expect_packets(multi, s, "an OPP range table reading a shaded colour");
  s.fusion = Fusion::PF_OPP;
  s.decision = Decision::MaxProperty;
  s.gradient_of_norm = true;
  expect_packets(multi, s, "the gradient of the norm");
  // A volume one voxel thick along an axis has no x (or y, z) pair.
  const Grid flat = test::grid_of({12, 10, 1}, {1, 1, 1});
  VolumeRenderer thin(device, flat, std::vector<float>(flat.voxels(), 0.7f), 1);
  expect_one_ray(thin, one_volume(), "one-voxel axis");
}

TEST(RenderPacket, RangeTablesOfEveryMethodMatchOneRayKernelAndReference) {
  // Each method's range table over what its rules may read (properties and labels; P&GF
  // |g|; MF, SF and CF the materials' opacities), rules that hold in some lanes of a packet
  // and not in others, the default where none holds; unlit and lit.
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  const struct {
    Fusion f;
    const char* table;
  } cases[] = {
      {Fusion::PF_OPP,
       R"({"ranges": [{"when": {"p1": [0.3, null], "p2": [null, 0.6]}, "select": 2},
                      {"when": {"m3": 1}, "select": 3}], "default": 1})"},
      {Fusion::PF_MPP,
       R"({"ranges": [{"when": {"p2": [0.25, 0.8]}, "weights": [1, 2, 0]}],
           "default": [0, 0, 1]})"},
      {Fusion::PGF_OPP,
       R"({"ranges": [{"when": {"g2": [0.02, null]}, "select": 2},
                      {"when": {"g3": [0.02, null], "p1": [null, 0.5]}, "select": 3}],
           "default": 1})"},
      {Fusion::PGF_MPP,
       R"({"ranges": [{"when": {"g1": [0.03, null]}, "weights": [1, 1, 0]}],
           "default": [0, 1, 3]})"},
      {Fusion::MF_OPP,
       R"({"ranges": [{"when": {"a2": [0.1, 0.5], "m3": [null, 0]}, "select": 2}],
           "default": 3})"},
      {Fusion::MF_MPP,
       R"({"ranges": [{"when": {"a1": [0.2, null]}, "weights": [2, 1, 0]},
                      {"when": {"m3": 1}, "weights": [0, 1, 1]}], "default": [1, 1, 1]})"},
      {Fusion::SF_MPP,
       R"({"ranges": [{"when": {"a3": [0.3, null]}, "weights": [0, 1, 2]}],
           "default": [1, 0, 0]})"},
      {Fusion::CF_OPP,
       R"({"ranges": [{"when": {"a1": [0.25, null]}, "select": 3}], "default": 2})"},
      {Fusion::CF_MPP,
       R"({"ranges": [{"when": {"p3": [0.2, 0.7]}, "weights": [1, 0, 1]}],
           "default": [0, 1, 0]})"},
  };
  for (const auto& c : cases)
    for (bool shade : {false, true}) {
      const RenderSettings st = user_decision(c.f, false, c.table, shade);
      SCOPED_TRACE(std::string(fusion_name(c.f)) + " ranges, shading " + std::to_string(shade));
      expect_packet_matches(r, sc, st, 16);
      // Some lanes take the first rule and some do not: the image is neither that rule's
      // result everywhere nor the default's (each as a fixed slot or fixed weights).
      const Image table = r.render(st);
      for (const RangeRule* rule : {&st.ranges.rules[0], &st.ranges.fallback}) {
        RenderSettings fixed = st;
        fixed.decision = Decision::Fixed;
        fixed.fixed_index = rule->select;
        fixed.weights = rule->weights;
        EXPECT_GT(test::max_diff(table, r.render(fixed)), 0.02)
            << (rule == &st.ranges.fallback ? "the default" : "the first rule") << " everywhere";
      }
    }
}

TEST(RenderPacket, ExpressionsOfEveryMethodMatchOneRayKernelAndReference) {
  // Each method's expression over what it may read, with arithmetic (the packet kernel
  // evaluates it without fma contraction, as the one-ray kernel does), logic, labels and
  // functions, MPP weights that are negative or all 0 somewhere (the max fallback); unlit
  // and lit.
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  const struct {
    Fusion f;
    const char* text;
  } cases[] = {
      {Fusion::PF_OPP, "p1 > 0.3 && p2 < 0.6 ? 2 : (m3 == 1 ? 3 : 1)"},
      {Fusion::PF_MPP, "p1 * 2 + 0.1, abs(p2 - 0.5), clamp(p3, 0.2, 0.6) - 0.3"},
      {Fusion::PGF_OPP, "g2 > 0.02 ? 2 : (g3 > 0.02 && p1 < 0.5 ? 3 : 1)"},
      {Fusion::PGF_MPP, "g1, g2 * 0.5, max(g3 - 0.01, 0)"},
      {Fusion::MF_OPP, "a2 >= 0.1 && a2 <= 0.5 && m3 <= 0 ? 2 : 1 + 2 * (a3 > a1)"},
      {Fusion::MF_MPP, "a1 > 0.2 ? 2 : 0, a2 - a3, m3 == 1"},
      {Fusion::SF_MPP, "a1 * a1 - 0.01, min(a2, 0.3), !(a3 > 0.3) || p1 > 0.9"},
      {Fusion::CF_OPP, "a1 >= 0.25 ? 3 : 1 + a2 * 2.5"},
      {Fusion::CF_MPP, "p3 >= 0.2 && p3 <= 0.7, 1 - p3 / 0.7, 0"},
  };
  for (const auto& c : cases)
    for (bool shade : {false, true}) {
      const RenderSettings st = user_decision(c.f, true, c.text, shade);
      SCOPED_TRACE(std::string(fusion_name(c.f)) + " " + c.text + ", shading " +
                   std::to_string(shade));
      expect_packet_matches(r, sc, st, 16);
    }
}

TEST(RenderPacket, DecisionsReadingColoursMatchOneRayKernelAndReference) {
  // Range tables and expressions over the colours (red1, green2, blue3): the materials'
  // (the tables' straight colours, gathered per slot for the decision) in MF-OPP, MF-MPP and
  // SF-MPP, the shaded ones of CF-OPP's and CF-MPP's pipelines; each rule holds in some lanes
  // of a packet and not in others.
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  struct Case {
    Fusion f;
    bool expression;
    const char* text;
  };
  const Case cases[] = {
      {Fusion::MF_OPP, false,
       R"({"ranges": [{"when": {"red1": [0.45, null]}, "select": 1},
                      {"when": {"green2": [0.3, 0.9]}, "select": 2}], "default": 3})"},
      {Fusion::MF_OPP, true, "blue3 > 0.4 ? 3 : (red1 > green2 ? 1 : 2)"},
      {Fusion::MF_MPP, true, "red1, green2 * a2, blue3"},
      {Fusion::CF_OPP, true, "blue3 > 0.4 ? 3 : (red1 > green2 ? 1 : 2)"},
      {Fusion::CF_OPP, false,
       R"({"ranges": [{"when": {"red1": [0.4, null]}, "select": 1},
                      {"when": {"green2": [0.3, 0.9]}, "select": 2}], "default": 3})"},
      {Fusion::CF_MPP, true, "red1 > 0.4 ? 1 : 0, green2, blue3 * a3"},
      {Fusion::CF_MPP, false,
       R"({"ranges": [{"when": {"red1": [0.3, null], "blue3": [null, 0.5]}, "weights": [1, 0, 2]}],
           "default": [0, 1, 1]})"},
      {Fusion::SF_MPP, false,
       R"({"ranges": [{"when": {"blue3": [0.35, null]}, "weights": [0, 1, 3]}],
           "default": [1, 1, 0]})"},
  };
  for (const Case& c : cases)
    for (bool shade : {false, true}) {
      const RenderSettings st = user_decision(c.f, c.expression, c.text, shade);
      SCOPED_TRACE(std::string(fusion_name(c.f)) + " " + c.text + " shading " +
                   std::to_string(shade));
      expect_packet_matches(r, sc, st, 16);
      // Not one slot's (or one weighting's) image everywhere: the colours decide per sample.
      const Image user = r.render(st);
      for (int k = 0; k < 3; ++k) {
        RenderSettings fixed = st;
        fixed.decision = Decision::Fixed;
        fixed.fixed_index = k;
        fixed.weights = {k == 0 ? 1.0f : 0.0f, k == 1 ? 1.0f : 0.0f, k == 2 ? 1.0f : 0.0f};
        EXPECT_GT(test::max_diff(user, r.render(fixed)), 0.02) << "slot " << k << " everywhere";
      }
    }
}

TEST(RenderPacket, TheNormsGradientServesEverySlot) {
  // One gradient, the norm's, shades every channel method (P&GF under a fixed slot: max
  // and proportional would compare equal magnitudes).
  const test::Blobs sc = test::blob_scene(3, 7.5);
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 3);
  for (Fusion f : {Fusion::PF_OPP, Fusion::PF_MPP, Fusion::PGF_OPP, Fusion::PGF_MPP, Fusion::MF_OPP,
                   Fusion::MF_MPP, Fusion::SF_MPP, Fusion::CF_OPP, Fusion::CF_MPP}) {
    RenderSettings st = three_channel_view();
    st.fusion = f;
    st.gradient_of_norm = true;
    st.decision = Decision::Proportional;
    if (f == Fusion::PGF_OPP || f == Fusion::PGF_MPP) {
      st.decision = Decision::Fixed;
      st.fixed_index = 2;
      st.weights = {0.2f, 0.3f, 0.5f};
    }
    SCOPED_TRACE(std::string(fusion_name(f)) + " with the norm's gradient");
    expect_packet_matches(r, sc, st, 16);
    // Not the channels' own gradients: the lit image changes.
    RenderSettings own = st;
    own.gradient_of_norm = false;
    EXPECT_GT(test::max_diff(r.render(st), r.render(own)), 0.01);
  }
}

TEST(RenderPacket, Sri24T1MatchesOneRayKernel) {
  // The VTK scene's volume (bench_render's sri24-t1) at 96x96.
  const std::string dir = test::data_dir() + "/sri24";
  if (!std::filesystem::exists(dir + "/spgr.nii.gz"))
    GTEST_SKIP() << dir << "/spgr.nii.gz not found: SRI24 packet test skipped";
  const Study sri = load_study({dir + "/spgr.nii.gz"});
  test::Blobs sc{sri.grid, sri.channels[0].to_float(), 1};
  VolumeRenderer r(Device::open(), sc.grid, sc.planar, 1);
  RenderSettings st = small_view(96, 96);
  st.fusion = Fusion::PF_OPP;
  st.tfs = {{{{300, {0, 0, 0, 0}}, {550, {0.8f, 0.5f, 0.3f, 0.05f}}, {800, {1, 1, 0.9f, 0.3f}}}}};
  expect_packet_matches(r, sc, st, 16);
}
