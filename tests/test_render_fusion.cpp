// The nine fusion methods (docs/fusion.md's table) on the device, each against a colour worked out
// by hand: three channels that are constant along an axis-aligned orthographic ray (they vary
// only across it, in x, so that every channel has its own gradient), one composited pixel.
// The expectations are plain arithmetic on the scene's numbers below, not the shared
// per-sample code (common/fusion_methods.h) or the scalar reference.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "render_test_util.hpp"
#include "voxfuse/decision.hpp"
#include "voxfuse/render.hpp"

using namespace voxfuse;

namespace {

// Declared tolerance per channel: float table lookups and the fast exp2 / log2 of the step
// correction over 8 segments stay within 1e-5; the methods' colours differ by 1e-2 and more.
constexpr double kTol = 1e-4;

struct Rgba {
  double r, g, b, a;
};

// The scene. On the centre ray channel i holds v_i and |g_i| = slope_i (per mm, along +x);
// its transfer function has colour C_i everywhere and opacity A_i * v (linear on [0, 1]), so
// its material there is m_i = (C_i, alpha_i):
//   v     = 0.5, 0.8, 0.3         |g| = 0.05, 0.02, 0.1
//   C_0 = (1, 0.2, 0.1)   alpha_0 = 0.5 * 0.6 = 0.30
//   C_1 = (0.1, 1, 0.3)   alpha_1 = 0.8 * 0.2 = 0.16
//   C_2 = (0.2, 0.3, 1)   alpha_2 = 0.3 * 0.8 = 0.24
// The study's table (PF-MPP, P&GF-MPP) maps a fused value v to (v, v / 2, v / 4, v / 2).
constexpr double kV[3] = {0.5, 0.8, 0.3}, kSlope[3] = {0.05, 0.02, 0.1};
constexpr double kC[3][3] = {{1, 0.2, 0.1}, {0.1, 1, 0.3}, {0.2, 0.3, 1}};
constexpr double kA[3] = {0.6, 0.2, 0.8};
const Rgba m0{1, 0.2, 0.1, 0.30}, m1{0.1, 1, 0.3, 0.16}, m2{0.2, 0.3, 1, 0.24};
Rgba study(double v) {
  return {v, v / 2, v / 4, v / 2};
}

// Volumes of 5 x 4 x 5 voxels of 1 mm: the ray along +y crosses 4 mm, 4 reference lengths,
// so a constant sample of opacity a leaves 1 - (1 - a)^4 (docs/fusion.md's step correction) and,
// over a transparent background, its own straight colour.
constexpr int kNx = 5, kNy = 4, kNz = 5;
double through(double a) {
  return 1 - std::pow(1 - a, 4);
}

// Phong (docs/fusion.md) with N = +-x and V = -y. Samples constant along the ray have gradients
// across it, N.V = 0, so which way the normal turns is rounding noise: two lights mirrored
// across the view plane, camera-frame directions (+-1, 0, 1), i.e. (+-1, -1, 0) / sqrt 2 in the
// world, light either side alike. The one facing N gives N.L = 1 / sqrt 2, and with
// H = L + V, |H|^2 = 2 + sqrt 2, N.H / |H| = N.L / sqrt(2 + sqrt 2); the other gives 0 and 0.
// Shininess 1.
Rgba lit(Rgba m, Surface k) {
  const double nl = 1 / std::sqrt(2.0), nh = nl / std::sqrt(2 + std::sqrt(2.0));
  const double diffuse = k.ka + k.kd * nl, spec = k.ks * nh;
  auto c = [&](double x) { return std::clamp(x * diffuse + spec, 0.0, 1.0); };
  return {c(m.r), c(m.g), c(m.b), m.a};
}
// Per-material surfaces: shininess 1 each, so any mix of them has shininess 1 too.
const Surface k0{0.2f, 0.6f, 0.4f, 1}, k1{0.1f, 0.9f, 0.0f, 1}, k2{0.3f, 0.3f, 0.2f, 1};
Surface mix(const double w[3]) {
  const Surface k[3] = {k0, k1, k2};
  Surface s{0, 0, 0, 1};
  for (int i = 0; i < 3; ++i) {
    s.ka += float(w[i] * k[i].ka);
    s.kd += float(w[i] * k[i].kd);
    s.ks += float(w[i] * k[i].ks);
  }
  return s;
}

// The three channels, planar.
std::vector<float> channels() {
  const Grid g = test::grid_of({kNx, kNy, kNz}, {1, 1, 1});
  std::vector<float> planar(size_t(g.voxels()) * 3);
  for (int k = 0; k < 3; ++k)
    for (int z = 0; z < kNz; ++z)
      for (int y = 0; y < kNy; ++y)
        for (int x = 0; x < kNx; ++x)
          planar[k * g.voxels() + g.index(x, y, z)] = float(kV[k] + kSlope[k] * (x - 2));
  return planar;
}

// Orthographic along +y (orbit azimuth 0), the centre pixel's ray through the voxel column
// x = 2, z = 2; no early termination, transparent background.
RenderSettings view() {
  RenderSettings st;
  st.width = st.height = 5;
  st.camera.orthographic = true;
  st.term_alpha = 2;
  st.background = {0, 0, 0, 0};
  st.shading = false;
  for (int k = 0; k < 3; ++k)
    st.tfs.push_back({{{0.0f, {float(kC[k][0]), float(kC[k][1]), float(kC[k][2]), 0}},
                       {1.0f, {float(kC[k][0]), float(kC[k][1]), float(kC[k][2]), float(kA[k])}}}});
  st.study_tf = {{{0.0f, {0, 0, 0, 0}}, {1.0f, {1, 0.5f, 0.25f, 0.5f}}}};
  st.weights = {0.5f, 0.3f, 0.2f};
  return st;
}

// Renders with the one-ray kernel and, where it serves the frame, the 16-ray packet kernel,
// and checks the centre pixel against the sample's colour s composited over 4 mm. Returns
// whether the packet kernel rendered the frame too.
bool expect_pixel(VolumeRenderer& r, RenderSettings st, const std::string& what, Rgba s) {
  bool packet_ran = false;
  for (int packet : {0, 16}) {
    st.packet = packet;
    const Image img = r.render(st);
    if (packet != 0 && r.last_stats().packet == 0) continue;  // the same one-ray frame
    packet_ran = packet != 0;
    const float* c = &img.rgba[(size_t(2) * img.width + 2) * 4];
    const std::string where = what + (packet ? " (packet kernel)" : "");
    EXPECT_NEAR(c[0], s.r, kTol) << where << ": red";
    EXPECT_NEAR(c[1], s.g, kTol) << where << ": green";
    EXPECT_NEAR(c[2], s.b, kTol) << where << ": blue";
    EXPECT_NEAR(c[3], through(s.a), kTol) << where << ": alpha";
    EXPECT_EQ(img.rgba[3], 0.0f) << where << ": the corner ray misses the volume";
  }
  return packet_ran;
}

RenderSettings with(RenderSettings st, Fusion f, Decision d) {
  st.fusion = f;
  st.decision = d;
  return st;
}

}  // namespace

TEST(RenderFusion, UnlitMethodsMatchHandComputedColours) {
  VolumeRenderer r(Device::open(), test::grid_of({kNx, kNy, kNz}, {1, 1, 1}), channels(), 3);
  const RenderSettings st = view();
  const Decision max = Decision::MaxProperty, prop = Decision::Proportional,
                 fixed = Decision::Fixed;
  // Proportional weights: on v, w = v / 1.6; on |g|, w = |g| / 0.17; on the materials'
  // opacities, w = alpha / 0.70. Fixed weights 0.5, 0.3, 0.2.

  // 1 PF-OPP: j = argmax v = 1, m_1.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::PF_OPP, max), "PF-OPP max", m1))
      << "the packet kernel serves unlit PF-OPP";
  // 2 PF-MPP: v' = sum w v, then the study's table.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::PF_MPP, prop), "PF-MPP proportional",
                           study((0.5 * 0.5 + 0.8 * 0.8 + 0.3 * 0.3) / 1.6)))
      << "the packet kernel serves unlit PF-MPP";
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::PF_MPP, fixed), "PF-MPP fixed",
                           study(0.5 * 0.5 + 0.3 * 0.8 + 0.2 * 0.3)));
  // 3 P&GF-OPP: j = argmax |g| = 2, m_2.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::PGF_OPP, max), "P&GF-OPP max", m2))
      << "the packet kernel serves unlit P&GF-OPP";
  // 4 P&GF-MPP: v' = sum w v with the weights of |g|.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::PGF_MPP, prop), "P&GF-MPP proportional",
                           study((0.05 * 0.5 + 0.02 * 0.8 + 0.1 * 0.3) / 0.17)));
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::PGF_MPP, fixed), "P&GF-MPP fixed",
                           study(0.5 * 0.5 + 0.3 * 0.8 + 0.2 * 0.3)));
  // 5 MF-OPP: j = argmax alpha = 0, m_0.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::MF_OPP, max), "MF-OPP max", m0))
      << "the packet kernel serves unlit MF-OPP";
  // 6 MF-MPP: m = sum w m_i, colour and opacity alike.
  const Rgba mf_prop{(0.30 * 1 + 0.16 * 0.1 + 0.24 * 0.2) / 0.70,
                     (0.30 * 0.2 + 0.16 * 1 + 0.24 * 0.3) / 0.70,
                     (0.30 * 0.1 + 0.16 * 0.3 + 0.24 * 1) / 0.70,
                     (0.30 * 0.30 + 0.16 * 0.16 + 0.24 * 0.24) / 0.70};
  const Rgba mf_fixed{0.5 * 1 + 0.3 * 0.1 + 0.2 * 0.2, 0.5 * 0.2 + 0.3 * 1 + 0.2 * 0.3,
                      0.5 * 0.1 + 0.3 * 0.3 + 0.2 * 1, 0.5 * 0.30 + 0.3 * 0.16 + 0.2 * 0.24};
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::MF_MPP, prop), "MF-MPP proportional", mf_prop))
      << "the packet kernel serves unlit MF-MPP";
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::MF_MPP, fixed), "MF-MPP fixed", mf_fixed));
  // Max: the one-hot of argmax alpha = 0, m_0.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::MF_MPP, max), "MF-MPP max", m0));
  // 7 SF-MPP: sum w shade(m_i); unlit, shade(m) = m, so it equals MF-MPP (docs/fusion.md).
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::SF_MPP, prop), "SF-MPP proportional", mf_prop));
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::SF_MPP, fixed), "SF-MPP fixed", mf_fixed));
  // 8 CF-OPP: c_i = m_i unlit; j = argmax of their alphas = 0.
  EXPECT_TRUE(expect_pixel(r, with(st, Fusion::CF_OPP, max), "CF-OPP max", m0))
      << "the packet kernel serves CF-OPP as MF-OPP";
  // 9 CF-MPP: premultiplied, alpha = sum w_i alpha_i, C = sum w_i alpha_i c_i / alpha. With
  // w_i = alpha_i / 0.70 the products w_i alpha_i are alpha_i^2 / 0.70 (0.09, 0.0256, 0.0576).
  const double sq = 0.09 + 0.0256 + 0.0576;
  EXPECT_TRUE(expect_pixel(
      r, with(st, Fusion::CF_MPP, prop), "CF-MPP proportional",
      {(0.09 * 1 + 0.0256 * 0.1 + 0.0576 * 0.2) / sq, (0.09 * 0.2 + 0.0256 * 1 + 0.0576 * 0.3) / sq,
       (0.09 * 0.1 + 0.0256 * 0.3 + 0.0576 * 1) / sq, sq / 0.70}));
  // Fixed: w_i alpha_i = 0.15, 0.048, 0.048.
  const double wa = 0.15 + 0.048 + 0.048;
  expect_pixel(
      r, with(st, Fusion::CF_MPP, fixed), "CF-MPP fixed",
      {(0.15 * 1 + 0.048 * 0.1 + 0.048 * 0.2) / wa, (0.15 * 0.2 + 0.048 * 1 + 0.048 * 0.3) / wa,
       (0.15 * 0.1 + 0.048 * 0.3 + 0.048 * 1) / wa, wa});
}

TEST(RenderFusion, LitMethodsMatchHandComputedColours) {
  // Phong with per-material surfaces k_i: where a method shades decides which coefficients
  // meet which colour, so MF-MPP (shade the mix with the mixed k) and SF-MPP (mix the shaded
  // colours) differ, and CF-MPP mixes shaded colours premultiplied.
  VolumeRenderer r(Device::open(), test::grid_of({kNx, kNy, kNz}, {1, 1, 1}), channels(), 3);
  RenderSettings st = view();
  st.shading = true;
  st.model = ShadingModel::Phong;
  st.lights = {Light{{1, 0, 1}}, Light{{-1, 0, 1}}};
  st.surfaces = {k0, k1, k2};
  const Decision max = Decision::MaxProperty, prop = Decision::Proportional;
  const double wv[3] = {0.5 / 1.6, 0.8 / 1.6, 0.3 / 1.6};
  const double wg[3] = {0.05 / 0.17, 0.02 / 0.17, 0.1 / 0.17};
  const double wa[3] = {0.30 / 0.70, 0.16 / 0.70, 0.24 / 0.70};

  expect_pixel(r, with(st, Fusion::PF_OPP, max), "PF-OPP", lit(m1, k1));
  expect_pixel(r, with(st, Fusion::PF_MPP, prop), "PF-MPP",
               lit(study((0.5 * 0.5 + 0.8 * 0.8 + 0.3 * 0.3) / 1.6), mix(wv)));
  expect_pixel(r, with(st, Fusion::PGF_OPP, max), "P&GF-OPP", lit(m2, k2));
  expect_pixel(r, with(st, Fusion::PGF_MPP, prop), "P&GF-MPP",
               lit(study((0.05 * 0.5 + 0.02 * 0.8 + 0.1 * 0.3) / 0.17), mix(wg)));
  expect_pixel(r, with(st, Fusion::MF_OPP, max), "MF-OPP", lit(m0, k0));
  const Rgba mixed{(0.30 * 1 + 0.16 * 0.1 + 0.24 * 0.2) / 0.70,
                   (0.30 * 0.2 + 0.16 * 1 + 0.24 * 0.3) / 0.70,
                   (0.30 * 0.1 + 0.16 * 0.3 + 0.24 * 1) / 0.70,
                   (0.30 * 0.30 + 0.16 * 0.16 + 0.24 * 0.24) / 0.70};
  expect_pixel(r, with(st, Fusion::MF_MPP, prop), "MF-MPP", lit(mixed, mix(wa)));
  const Rgba c0 = lit(m0, k0), c1 = lit(m1, k1), c2 = lit(m2, k2);
  expect_pixel(
      r, with(st, Fusion::SF_MPP, prop), "SF-MPP",
      {wa[0] * c0.r + wa[1] * c1.r + wa[2] * c2.r, wa[0] * c0.g + wa[1] * c1.g + wa[2] * c2.g,
       wa[0] * c0.b + wa[1] * c1.b + wa[2] * c2.b, mixed.a});
  // Shading keeps opacity, so the max decision on the shaded alphas still takes c_0.
  expect_pixel(r, with(st, Fusion::CF_OPP, max), "CF-OPP", c0);
  const double p0 = wa[0] * 0.30, p1 = wa[1] * 0.16, p2 = wa[2] * 0.24, sum = p0 + p1 + p2;
  expect_pixel(
      r, with(st, Fusion::CF_MPP, prop), "CF-MPP",
      {(p0 * c0.r + p1 * c1.r + p2 * c2.r) / sum, (p0 * c0.g + p1 * c1.g + p2 * c2.g) / sum,
       (p0 * c0.b + p1 * c1.b + p2 * c2.b) / sum, sum});
  // The methods' colours are apart by far more than the tolerance (so none could stand in
  // for another): MF-MPP and SF-MPP here by the blue of k_2's weaker diffuse term.
  EXPECT_GT(std::fabs(lit(mixed, mix(wa)).b - (wa[0] * c0.b + wa[1] * c1.b + wa[2] * c2.b)),
            100 * kTol);
}

// The same scene lit with the cluster's one surface (no per-slot coefficients): the frames
// the 16-ray packet kernel serves on CPUs, every method, each against the same
// hand-computed colours (and the one-ray kernel's, which expect_pixel checks as well).
TEST(RenderFusion, LitMethodsOnRayPacketsMatchHandComputedColours) {
  VolumeRenderer r(Device::open(), test::grid_of({kNx, kNy, kNz}, {1, 1, 1}), channels(), 3);
  RenderSettings st = view();
  st.shading = true;
  st.model = ShadingModel::Phong;
  st.lights = {Light{{1, 0, 1}}, Light{{-1, 0, 1}}};
  // Bright enough that lit full-strength channels clamp (1 * (0.5 + 0.8 / sqrt 2) + spec > 1),
  // so mixing lit colours (SF) and lighting the mix (MF) differ.
  const Surface kc{0.5f, 0.8f, 0.4f, 1};
  st.ka = kc.ka, st.kd = kc.kd, st.ks = kc.ks, st.shininess = kc.shininess;
  const Decision max = Decision::MaxProperty, prop = Decision::Proportional,
                 fixed = Decision::Fixed;
  const double wa[3] = {0.30 / 0.70, 0.16 / 0.70, 0.24 / 0.70};
  const double wf[3] = {0.5, 0.3, 0.2};
  const Rgba c0 = lit(m0, kc), c1 = lit(m1, kc), c2 = lit(m2, kc);
  auto served = [&](Fusion f, Decision d, const std::string& what, Rgba want) {
    EXPECT_TRUE(expect_pixel(r, with(st, f, d), what, want)) << what << ": not on ray packets";
  };
  served(Fusion::PF_OPP, max, "PF-OPP", c1);
  served(Fusion::PF_MPP, prop, "PF-MPP proportional",
         lit(study((0.5 * 0.5 + 0.8 * 0.8 + 0.3 * 0.3) / 1.6), kc));
  const double wg[3] = {0.05 / 0.17, 0.02 / 0.17, 0.1 / 0.17};
  served(Fusion::PGF_OPP, max, "P&GF-OPP", c2);
  served(Fusion::PGF_MPP, prop, "P&GF-MPP proportional",
         lit(study(wg[0] * 0.5 + wg[1] * 0.8 + wg[2] * 0.3), kc));
  served(Fusion::MF_OPP, max, "MF-OPP", c0);
  const Rgba mixed{(0.30 * 1 + 0.16 * 0.1 + 0.24 * 0.2) / 0.70,
                   (0.30 * 0.2 + 0.16 * 1 + 0.24 * 0.3) / 0.70,
                   (0.30 * 0.1 + 0.16 * 0.3 + 0.24 * 1) / 0.70,
                   (0.30 * 0.30 + 0.16 * 0.16 + 0.24 * 0.24) / 0.70};
  served(Fusion::MF_MPP, prop, "MF-MPP proportional", lit(mixed, kc));
  served(Fusion::MF_MPP, max, "MF-MPP max", c0);
  auto sum3 = [](const double w[3], Rgba a, Rgba b, Rgba c, double alpha) {
    return Rgba{w[0] * a.r + w[1] * b.r + w[2] * c.r, w[0] * a.g + w[1] * b.g + w[2] * c.g,
                w[0] * a.b + w[1] * b.b + w[2] * c.b, alpha};
  };
  served(Fusion::SF_MPP, prop, "SF-MPP proportional", sum3(wa, c0, c1, c2, mixed.a));
  served(Fusion::SF_MPP, fixed, "SF-MPP fixed",
         sum3(wf, c0, c1, c2, 0.5 * 0.30 + 0.3 * 0.16 + 0.2 * 0.24));
  served(Fusion::CF_OPP, max, "CF-OPP", c0);
  const double p0 = wa[0] * 0.30, p1 = wa[1] * 0.16, p2 = wa[2] * 0.24, sum = p0 + p1 + p2;
  served(Fusion::CF_MPP, prop, "CF-MPP proportional",
         {(p0 * c0.r + p1 * c1.r + p2 * c2.r) / sum, (p0 * c0.g + p1 * c1.g + p2 * c2.g) / sum,
          (p0 * c0.b + p1 * c1.b + p2 * c2.b) / sum, sum});
  // With one surface, lighting a mix (MF) and mixing lit colours (SF) differ only where the
  // lit colours clamp: here by far more than the tolerance.
  EXPECT_GT(std::fabs(lit(mixed, kc).r - sum3(wa, c0, c1, c2, 0).r) +
                std::fabs(lit(mixed, kc).g - sum3(wa, c0, c1, c2, 0).g) +
                std::fabs(lit(mixed, kc).b - sum3(wa, c0, c1, c2, 0).b),
            10 * kTol);
}

TEST(RenderFusion, ColourFusionDecidesOnShadedColours) {
  // One expression, red1 > 0.9 ? 1 : 3, under MF-OPP and CF-OPP: MF reads the material's red
  // (C_0's 1), CF the shaded colour's, lit(m_0, k_0).r = 0.2 + 0.6 / sqrt 2 + 0.4 N.H = 0.777.
  VolumeRenderer r(Device::open(), test::grid_of({kNx, kNy, kNz}, {1, 1, 1}), channels(), 3);
  RenderSettings st = view();
  st.shading = true;
  st.lights = {Light{{1, 0, 1}}, Light{{-1, 0, 1}}};
  st.surfaces = {k0, k1, k2};
  ASSERT_LT(lit(m0, k0).r, 0.9);
  for (Fusion f : {Fusion::MF_OPP, Fusion::CF_OPP}) {
    st.fusion = f;
    st.decision = Decision::Expression;
    st.expression = parse_decision_expression("red1 > 0.9 ? 1 : 3", 3, false, decision_inputs(f));
    expect_pixel(r, st, fusion_name(f), f == Fusion::MF_OPP ? lit(m0, k0) : lit(m2, k2));
  }
}
