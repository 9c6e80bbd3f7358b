// The ray caster's shading functions, materials and gradient methods: every shading model,
// both light kinds with attenuation, depth cueing, value shading and constant opacity, and
// each gradient method (per component and of the norm, precomputed and on the fly), device
// against the scalar reference under the declared tolerance (render_test_util.hpp), on the fly
// against precomputed under the same tolerance, and analytic cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "common/gradient.h"
#include "common/shading.h"
#include "render/raycast/raycast_setup.hpp"
#include "render_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

using namespace voxfuse;
using voxfuse::test::expect_close;
using voxfuse::test::grid_of;
using voxfuse::test::max_diff;
using voxfuse::test::small_view;

namespace {

RenderSettings small() {
  return small_view();
}

// Three materials (one transparent) for the probability modes.
std::vector<Material> three_materials() {
  return {{{1, 0.2f, 0.1f}, 0.3f}, {{0.1f, 0.9f, 0.2f}, 0.0f}, {{0.2f, 0.4f, 1}, 0.7f}};
}
// Three channel transfer functions and the study's.
void channel_tfs(RenderSettings& st) {
  const std::array<float, 3> hue[3] = {{1, 0.3f, 0.1f}, {0.2f, 1, 0.3f}, {0.3f, 0.4f, 1}};
  st.tfs.clear();
  for (int k = 0; k < 3; ++k)
    st.tfs.push_back({{{0.1f, {0, 0, 0, 0}},
                       {0.6f, {hue[k][0], hue[k][1], hue[k][2], 0.4f}},
                       {1.0f, {1, 1, 1, 0.8f}}}});
  st.study_tf = {{{0.0f, {0, 0, 0, 0}}, {0.8f, {1, 0.8f, 0.5f, 0.6f}}}};
}

const float* centre(const Image& img) {
  return &img.rgba[(size_t(img.height / 2) * img.width + img.width / 2) * 4];
}

// A 6 x 20 x 6 slab of `value` seen orthographically along +y from 60 mm: the centre ray
// crosses 20 * 1.5 = 30 mm; its first sample (step 0.5 voxel) lies 45.375 mm from the eye.
struct Slab {
  Grid grid = grid_of({6, 20, 6}, {1.0, 1.5, 1.0});
  std::vector<float> v;
  explicit Slab(float value) : v(grid.voxels(), value) {}
};
RenderSettings slab_settings() {
  RenderSettings st;
  st.width = st.height = 9;
  st.camera.orthographic = true;
  st.camera.distance_mm = 60;
  st.term_alpha = 2;
  st.background = {0, 0, 0, 1};
  return st;
}
constexpr double kFirstSampleMm = 60 - 15 + 0.375;

}  // namespace

TEST(RenderShading, DefaultPipelineKeepsItsBuildOptions) {
  // The default (Phong, one headlight, precomputed Sobel) names no new option, so its
  // program and its cache key are those of before.
  const test::Blobs b = test::blob_scene(3);
  RenderSettings st = small();
  st.materials = three_materials();
  auto s = render_detail::make_setup(b.grid, 3, st);
  EXPECT_EQ(s.options,
            "-D VF_NPROPS=2 -D VF_NGRAD=1 -D VF_FUSION=0 -D VF_DECISION=0 -D VF_SHADING=1");
  st.gradient = GradientMethod::Central;
  st.gradient_on_the_fly = true;
  st.attenuation = {1, 0.1f, 0};
  st.depth_cue = 0.5f;
  st.lights[0].point = true;
  s = render_detail::make_setup(b.grid, 3, st);
  EXPECT_EQ(s.options,
            "-D VF_NPROPS=2 -D VF_NGRAD=1 -D VF_FUSION=0 -D VF_DECISION=0 -D VF_SHADING=1 "
            "-D VF_POINT_LIGHTS=1 -D VF_ATTEN=1 -D VF_DEPTH_CUE=1 -D VF_GRAD_METHOD=1 "
            "-D VF_GRAD_OTF=1");
  // Unlit, no gradient is read, so the gradient options drop out.
  st.model = ShadingModel::EmissionOnly;
  s = render_detail::make_setup(b.grid, 3, st);
  EXPECT_EQ(s.grads, 0);
  EXPECT_EQ(s.options.find("VF_GRAD"), std::string::npos) << s.options;
  EXPECT_GT(s.params.term_alpha, 1) << "emission only never terminates early";
}

TEST(RenderShading, ShadingModelsMatchReference) {
  const test::Blobs b = test::blob_scene(3);
  VolumeRenderer r(Device::open(), b.grid, b.planar, 3);
  RenderSettings st = small();
  st.materials = three_materials();
  channel_tfs(st);
  st.hybrid_gradient = 0.4f;
  st.lights = {Light{}, Light{{1, 1, 0.5f}, {0.6f, 0.5f, 0.3f}}};
  for (Fusion f : {Fusion::Composed, Fusion::ClassDecision, Fusion::MF_MPP, Fusion::CF_OPP})
    for (ShadingModel m : {ShadingModel::EmissionAbsorption, ShadingModel::Phong,
                           ShadingModel::EmissionOnly, ShadingModel::Hybrid}) {
      st.fusion = f;
      st.model = m;
      SCOPED_TRACE(std::string(fusion_name(f)) + " " + shading_model_name(m));
      expect_close(r.render(st), render_reference(b.grid, b.planar, 3, st));
    }
  // The models differ: emission only is brighter than emission + absorption, hybrid lies
  // between unlit and Phong.
  st.fusion = Fusion::Composed;
  st.model = ShadingModel::EmissionAbsorption;
  const Image ea = r.render(st);
  st.model = ShadingModel::EmissionOnly;
  const Image em = r.render(st);
  st.model = ShadingModel::Phong;
  const Image ph = r.render(st);
  st.model = ShadingModel::Hybrid;
  const Image hy = r.render(st);
  EXPECT_GT(max_diff(ea, em), 0.05);
  EXPECT_GT(max_diff(ea, ph), 0.05);
  EXPECT_GT(max_diff(hy, ph), 0.02);
  EXPECT_GT(max_diff(hy, ea), 0.02);
}

TEST(RenderShading, LightsAttenuationDepthCueValueAndConstantOpacityMatchReference) {
  const test::Blobs b = test::blob_scene(3);
  VolumeRenderer r(Device::open(), b.grid, b.planar, 3);
  RenderSettings base = small();
  base.materials = three_materials();
  channel_tfs(base);
  Light point;
  point.point = true;
  point.position = {20, 10, -40};  // right of, above and beyond the eye, toward the volume
  point.colour = {0.9f, 0.8f, 0.7f};
  struct Case {
    const char* name;
    void (*set)(RenderSettings&, const Light&);
  };
  const Case cases[] = {
      {"two directional lights, attenuated",
       [](RenderSettings& s, const Light&) {
         s.lights = {Light{}, Light{{-1, 0.5f, 1}, {0.5f, 0.5f, 0.8f}}};
         s.attenuation = {0.5f, 0.01f, 0.0002f};
       }},
      {"a point light", [](RenderSettings& s, const Light& p) { s.lights = {p}; }},
      {"a point and a directional light, attenuated",
       [](RenderSettings& s, const Light& p) {
         s.lights = {p, Light{}};
         s.attenuation = {0.3f, 0.02f, 0.0001f};
       }},
      {"hybrid with a point light",
       [](RenderSettings& s, const Light& p) {
         s.model = ShadingModel::Hybrid;
         s.hybrid_gradient = 0.4f;
         s.lights = {p};
         s.attenuation = {1, 0.005f, 0};
       }},
      {"depth cueing, fitted",
       [](RenderSettings& s, const Light&) {
         s.depth_cue = 0.8f;
         s.background = {0.2f, 0.3f, 0.5f, 1};
       }},
      {"depth cueing, unlit, given range",
       [](RenderSettings& s, const Light&) {
         s.model = ShadingModel::EmissionAbsorption;
         s.depth_cue = 1;
         s.cue_near_mm = 40;
         s.cue_far_mm = 70;
       }},
      {"value shading", [](RenderSettings& s, const Light&) { s.grey_value = true; }},
      {"constant opacity", [](RenderSettings& s, const Light&) {
         s.constant_opacity = {0.1f, 0.05f, 0.2f};
       }}};
  for (const Case& c : cases)
    for (Fusion f : {Fusion::Composed, Fusion::SF_MPP, Fusion::PF_MPP}) {
      RenderSettings st = base;
      st.fusion = f;
      c.set(st, point);
      SCOPED_TRACE(std::string(c.name) + ", " + fusion_name(f));
      const Image dev = r.render(st);
      expect_close(dev, render_reference(b.grid, b.planar, 3, st));
      // Constant opacity applies to the objects' TFs, not the study's (PF-MPP reads only it).
      if (std::string(c.name) == "constant opacity" && f == Fusion::PF_MPP) continue;
      EXPECT_GT(max_diff(dev, r.render([&] {
                  RenderSettings plain = base;
                  plain.fusion = f;
                  return plain;
                }())),
                0.02)
          << "the option changes the image";
    }
}

TEST(RenderShading, GradientMethodsMatchReferenceAndOnTheFlyMatchesPrecomputed) {
  const test::Blobs b = test::blob_scene(3);
  VolumeRenderer r(Device::open(), b.grid, b.planar, 3);
  RenderSettings st = small();
  st.materials = three_materials();
  channel_tfs(st);
  st.lights = {Light{}, Light{{1, 1, 0.5f}, {0.6f, 0.5f, 0.3f}}};
  struct Pipe {
    Fusion f;
    bool norm;
  };
  // Composed: the density's gradient; SF-MPP and P&GF-OPP (whose decision reads |g|): per
  // channel and of the norm.
  const Pipe pipes[] = {{Fusion::Composed, false}, {Fusion::GradientOpacity, false},
                        {Fusion::SF_MPP, false},   {Fusion::SF_MPP, true},
                        {Fusion::PGF_OPP, false},  {Fusion::MF_MPP, true}};
  for (const Pipe& pp : pipes) {
    Image by_method[4];
    for (int m = 0; m < 4; ++m) {
      st.fusion = pp.f;
      st.gradient_of_norm = pp.norm;
      st.gradient = GradientMethod(m);
      const std::string what = std::string(fusion_name(pp.f)) + (pp.norm ? " norm " : " ") +
                               gradient_method_name(st.gradient);
      st.gradient_on_the_fly = false;
      const Image pre = r.render(st);
      {
        SCOPED_TRACE(what + " precomputed vs reference");
        expect_close(pre, render_reference(b.grid, b.planar, 3, st));
      }
      st.gradient_on_the_fly = true;
      const Image otf = r.render(st);
      {
        SCOPED_TRACE(what + " on the fly vs reference");
        expect_close(otf, render_reference(b.grid, b.planar, 3, st));
      }
      // P&GF's decision and Eq. 9 read |g|: precomputed, the interpolated |G|; on the fly,
      // |interpolated g|, which differ where |G| bends; the shaded colour agrees elsewhere.
      if (pp.f != Fusion::PGF_OPP && pp.f != Fusion::GradientOpacity) {
        SCOPED_TRACE(what + " on the fly vs precomputed");
        expect_close(otf, pre);
      }
      by_method[m] = pre;
    }
    // The methods are really different kernels: forward and backward differ from central.
    EXPECT_GT(max_diff(by_method[2], by_method[3]), 0.01) << fusion_name(pp.f);
    EXPECT_GT(max_diff(by_method[1], by_method[2]), 0.005) << fusion_name(pp.f);
  }
  // Per component and of the norm differ on three channels.
  st.fusion = Fusion::SF_MPP;
  st.gradient = GradientMethod::Sobel;
  st.gradient_on_the_fly = false;
  st.gradient_of_norm = false;
  const Image per = r.render(st);
  st.gradient_of_norm = true;
  EXPECT_GT(max_diff(per, r.render(st)), 0.02);
}

TEST(RenderShading, DifferencesOfALinearFieldAreExactPerVoxelAndOnTheFly) {
  // f = x + 3y - 2z (index units) on an anisotropic grid: every method gives the world
  // gradient (2, 1.5, -1.6) inside, per voxel and at any sample position one voxel in.
  const Grid g = grid_of({9, 8, 7}, {0.5, 2.0, 1.25});
  std::vector<float> f(g.voxels() * 3);
  for (int z = 0; z < 7; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 9; ++x) {
        const float v = 1.0f * x + 3.0f * y - 2.0f * z + 20;
        f[g.index(x, y, z)] = v;
        f[g.voxels() + g.index(x, y, z)] = 0;  // the norm of (v, 0, 0) is v (v > 0)
        f[2 * g.voxels() + g.index(x, y, z)] = 0;
      }
  RenderSettings st;
  for (int k = 0; k < 3; ++k) st.tfs.push_back({{{0, {1, 1, 1, 0}}, {1, {1, 1, 1, 1}}}});
  st.fusion = Fusion::SF_MPP;
  const auto s = render_detail::make_setup(g, 3, st);
  const double want[3] = {1.0 / 0.5, 3.0 / 2.0, -2.0 / 1.25};
  for (int m = 0; m < 4; ++m) {
    const auto grad = render_detail::gradient_reference(s.params, f.data(), m);
    const size_t i = g.index(4, 4, 3) * 4;
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(grad[i + a], want[a], 1e-5) << "method " << m;
    for (float x = 1; x <= 7; x += 0.73f)
      for (float y = 1; y <= 6; y += 0.81f)
        for (float z = 1; z <= 5; z += 0.67f)
          for (int field : {VF_GFIELD_CHANNELS, VF_GFIELD_NORM}) {
            const VfVec3 gv = vf_gradient_otf(&s.params, f.data(), long(g.voxels()),
                                              vf_vec3(x, y, z), m, field, 0);
            ASSERT_NEAR(gv.x, want[0], 1e-4) << m << " at " << x << "," << y << "," << z;
            ASSERT_NEAR(gv.y, want[1], 1e-4) << m << " at " << x << "," << y << "," << z;
            ASSERT_NEAR(gv.z, want[2], 1e-4) << m << " at " << x << "," << y << "," << z;
          }
  }
  // At the border the one-sided stencils clamp: the forward difference on the last x
  // plane is 0, the backward one on the first.
  const auto fwd = render_detail::gradient_reference(s.params, f.data(), VF_GRAD_FORWARD);
  const auto bwd = render_detail::gradient_reference(s.params, f.data(), VF_GRAD_BACKWARD);
  EXPECT_EQ(fwd[g.index(8, 4, 3) * 4], 0.0f);
  EXPECT_EQ(bwd[g.index(0, 4, 3) * 4], 0.0f);
  EXPECT_NEAR(fwd[g.index(0, 4, 3) * 4], want[0], 1e-5);
}

TEST(RenderShading, PointAndDirectionalLightAttenuationAtAKnownDistance) {
  // A homogeneous opaque slab (zero gradient: N = V), lit only diffusely by a light at the
  // eye or a headlight; the centre ray's first sample, 45.375 mm away, gives the pixel:
  // c * kd * att(d), att(d) = 1 / (a + b d + c d^2).
  const Slab slab(1.0f);
  RenderSettings st = slab_settings();
  st.materials = {{{0.8f, 0.6f, 0.4f}, 1.0f}};
  st.ka = 0, st.kd = 1, st.ks = 0;
  st.attenuation = {0.5f, 0.01f, 0.0002f};
  const double d = kFirstSampleMm;
  const double att = 1 / (0.5 + 0.01 * d + 0.0002 * d * d);
  VolumeRenderer r(Device::open(), slab.grid, slab.v, 1);
  for (bool point : {false, true}) {
    st.lights = {Light{}};
    st.lights[0].point = point;  // at the image-plane centre, on the centre ray
    for (const Image& img : {r.render(st), render_reference(slab.grid, slab.v, 1, st)}) {
      const float* c = centre(img);
      EXPECT_NEAR(c[0], 0.8 * att, 2e-4) << (point ? "point" : "directional");
      EXPECT_NEAR(c[1], 0.6 * att, 2e-4) << (point ? "point" : "directional");
      EXPECT_NEAR(c[2], 0.4 * att, 2e-4) << (point ? "point" : "directional");
    }
  }
  // The same light 30 mm further back (z toward the viewer): d grows by 30 mm.
  st.lights[0].point = true;
  st.lights[0].position = {0, 0, 30};
  const double att2 = 1 / (0.5 + 0.01 * (d + 30) + 0.0002 * (d + 30) * (d + 30));
  EXPECT_NEAR(centre(r.render(st))[0], 0.8 * att2, 2e-4);
  // And the shading function itself, at a chosen point: the light 10 mm above the sample.
  RaycastParams p = render_detail::make_setup(slab.grid, 1, st).params;
  p.lights = 1;
  p.light_dir[0][0] = 3, p.light_dir[0][1] = 4, p.light_dir[0][2] = 10, p.light_dir[0][3] = 1;
  p.light_col[0][0] = p.light_col[0][1] = p.light_col[0][2] = 1;
  p.atten[0] = 1, p.atten[1] = 0.1f, p.atten[2] = 0.01f;
  const VfRgba m = vf_rgba(0.9f, 0.5f, 0.3f, 1);
  const VfRgba lit = vf_phong_lit(&p, m, vf_cluster_surface(&p), vf_vec3(0, 0, 1), vf_vec3(0, 0, 1),
                                  vf_vec3(3, 4, 0), 500.0f, 1, 1);
  EXPECT_NEAR(lit.r, 0.9 / 3, 1e-6);  // N.L = 1, att(10) = 1 / (1 + 1 + 1)
  EXPECT_NEAR(lit.g, 0.5 / 3, 1e-6);
}

TEST(RenderShading, EmissionOnlyOfAHomogeneousSlabIsLinearInItsLength) {
  // No absorption: the centre pixel is c * a * length / ref = c * 0.01 * 30 / 1, whatever the
  // step; emission + absorption gives c * (1 - 0.99^30), less.
  const Slab slab(1.0f);
  RenderSettings st = slab_settings();
  st.materials = {{{0.2f, 0.6f, 1.0f}, 0.01f}};
  st.model = ShadingModel::EmissionOnly;
  VolumeRenderer r(Device::open(), slab.grid, slab.v, 1);
  for (float step : {0.5f, 0.37f, 1.0f}) {
    st.step_vox = step;
    for (const Image& img : {r.render(st), render_reference(slab.grid, slab.v, 1, st)}) {
      const float* c = centre(img);
      EXPECT_NEAR(c[0], 0.2 * 0.3, 1e-4) << "step " << step;
      EXPECT_NEAR(c[1], 0.6 * 0.3, 1e-4) << "step " << step;
      EXPECT_NEAR(c[2], 1.0 * 0.3, 1e-4) << "step " << step;
    }
  }
  st.model = ShadingModel::EmissionAbsorption;
  EXPECT_NEAR(centre(r.render(st))[2], 1 - std::pow(0.99, 30), 1e-4);
}

TEST(RenderShading, ConstantOpacityReplacesTheTransferFunctionsOpacity) {
  // A slab of value 0.5 whose TF gives opacity 0.3 there; constant 0.05 gives Beer-Lambert
  // of 0.05 over 30 mm, and a probability material's opacity is replaced alike.
  const Slab slab(0.5f);
  RenderSettings st = slab_settings();
  st.background = {0, 0, 0, 0};
  st.shading = false;
  st.fusion = Fusion::PF_OPP;
  st.tfs = {{{{0.0f, {1, 1, 1, 0}}, {1.0f, {1, 1, 1, 0.6f}}}}};
  st.constant_opacity = {0.05f};
  const double want = 1 - std::pow(0.95, 30);
  VolumeRenderer r(Device::open(), slab.grid, slab.v, 1);
  EXPECT_NEAR(centre(r.render(st))[3], want, 1e-3);
  EXPECT_NEAR(centre(render_reference(slab.grid, slab.v, 1, st))[3], want, 1e-3);
  st.constant_opacity.clear();
  EXPECT_NEAR(centre(r.render(st))[3], 1 - std::pow(0.7, 30), 1e-3) << "without: the TF's 0.3";
  st.fusion = Fusion::Composed;
  st.materials = {{{1, 1, 1}, 0.6f}};
  st.constant_opacity = {0.05f};
  const Slab ones(1.0f);
  VolumeRenderer r1(Device::open(), ones.grid, ones.v, 1);
  EXPECT_NEAR(centre(r1.render(st))[3], want, 1e-3);
}

TEST(RenderShading, DepthCueingAndValueShadingOnASlab) {
  // An opaque slab's centre pixel is its first sample, 45.375 mm deep: with near 40, far 50
  // and strength 0.8 it moves 0.8 * 0.5375 of the way to the background.
  const Slab slab(1.0f);
  RenderSettings st = slab_settings();
  st.shading = false;
  st.materials = {{{0.9f, 0.5f, 0.1f}, 1.0f}};
  st.background = {0.1f, 0.2f, 0.9f, 1};
  st.depth_cue = 0.8f;
  st.cue_near_mm = 40;
  st.cue_far_mm = 50;
  const double f = 0.8 * (kFirstSampleMm - 40) / 10;
  VolumeRenderer r(Device::open(), slab.grid, slab.v, 1);
  for (const Image& img : {r.render(st), render_reference(slab.grid, slab.v, 1, st)}) {
    const float* c = centre(img);
    EXPECT_NEAR(c[0], 0.9 + f * (0.1 - 0.9), 1e-4);
    EXPECT_NEAR(c[1], 0.5 + f * (0.2 - 0.5), 1e-4);
    EXPECT_NEAR(c[2], 0.1 + f * (0.9 - 0.1), 1e-4);
  }
  // Value shading: a channel of 0.25 under a red TF over [0, 1] is grey 0.25.
  const Slab quarter(0.25f);
  RenderSettings sv = slab_settings();
  sv.shading = false;
  sv.fusion = Fusion::PF_OPP;
  sv.tfs = {{{{0.0f, {1, 0, 0, 1}}, {1.0f, {1, 0, 0, 1}}}}};
  sv.grey_value = true;
  const Image img = VolumeRenderer(Device::open(), quarter.grid, quarter.v, 1).render(sv);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(centre(img)[k], 0.25, 1e-4) << "channel " << k;
}

TEST(RenderShading, BadShadingSettingsAreOneLineErrors) {
  const test::Blobs b = test::blob_scene(3);
  RenderSettings st = small();
  st.materials = three_materials();
  auto fails = [&](RenderSettings s, const std::string& part) {
    try {
      render_detail::make_setup(b.grid, 3, s);
      ADD_FAILURE() << "no error for " << part;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    }
  };
  RenderSettings s = st;
  s.attenuation = {0, 0, 0};
  fails(s, "attenuation");
  s = st;
  s.ks = -0.5f;  // the cluster's coefficients are checked as a surface's are
  fails(s, "shading ks must be finite and >= 0");
  s = st;
  s.shininess = 0;
  fails(s, "shading shininess must be finite and positive");
  s = st;
  s.constant_opacity = {0.1f};
  fails(s, "1 constant opacities for 3");
  s = st;
  s.model = ShadingModel::Hybrid;
  s.hybrid_gradient = 0;
  fails(s, "hybrid gradient");
  s = st;
  s.fusion = Fusion::Iso;
  s.model = ShadingModel::EmissionOnly;  // point lights are fine on surfaces; emission is not
  fails(s, "iso surfaces take Phong or emission-absorption");
  EXPECT_THROW(parse_shading_model("toon"), Error);
  EXPECT_THROW(parse_gradient_method("sobol"), Error);
  EXPECT_EQ(parse_shading_model("surface"), ShadingModel::Phong);
  EXPECT_EQ(parse_shading_model("Emission-Absorption"), ShadingModel::EmissionAbsorption);
  EXPECT_EQ(parse_gradient_method("Central"), GradientMethod::Central);
}

TEST(RenderShading, CommandLineTakesTheShadingAndGradientFlags) {
  const std::string dir = test::scratch_dir();
  const std::string cli = VOXFUSE_CLI;
  ASSERT_EQ(
      std::system((cli + " phantom -q --dims 40 36 48 -o " + dir + "/ph > /dev/null").c_str()), 0);
  const std::string render = cli + " render -q --size 48 40 --probs " + dir + "/ph";
  ASSERT_EQ(std::system((render + " -o " + dir + "/plain.exr > /dev/null").c_str()), 0);
  ASSERT_EQ(std::system((render +
                         " --shading hybrid --point-light 30 10 0 --attenuation 1 0.01 0"
                         " --depth-cue 0.5 --gradient central --gradient-on-the-fly -o " +
                         dir + "/lit.exr > /dev/null")
                            .c_str()),
            0);
  const Image plain = read_image(dir + "/plain.exr"), lit = read_image(dir + "/lit.exr");
  ASSERT_EQ(lit.width, 48);
  for (float v : lit.rgba) ASSERT_FALSE(std::isnan(v));
  EXPECT_GT(max_diff(plain, lit), 0.05) << "the flags reach the renderer";
  EXPECT_NE(std::system((render + " --shading toon -o " + dir + "/x.png 2> /dev/null").c_str()), 0);
  EXPECT_NE(std::system((render + " --gradient sobol -o " + dir + "/x.png 2> /dev/null").c_str()),
            0);
}
