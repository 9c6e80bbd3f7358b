// The ray caster over channels on their own grids (host/render/raycast/own_grids.cpp, the
// vf_own_* functions of kernels/common/raycast_shared.h): each channel sampled in its own
// voxels, rays on a reference grid. Against the same channels sampled on one grid, the
// device against the scalar reference, and what it refuses.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "render_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/render.hpp"

using namespace voxfuse;
using voxfuse::test::centred;
using voxfuse::test::expect_close;
using voxfuse::test::sample;

namespace {

// The analytic object's two channels (values 100..340 and 120..300) through ramps that leave
// the outer shell (100 / 300) transparent, so the core and the spot are what the rays see
// (the shell is flat: lit, its gradient's direction would be rounding).
RenderSettings view(Fusion f) {
  RenderSettings st = test::small_view(64, 56);
  st.fusion = f;
  st.camera.fit = CameraFit::Grid;
  st.tfs = {{{{150, {0, 0, 0, 0}}, {220, {1, 0.5f, 0.2f, 0.4f}}, {340, {1, 1, 0.8f, 0.9f}}}},
            {{{120, {0.2f, 0.4f, 1, 0.6f}}, {210, {0.3f, 1, 0.5f, 0.3f}}, {290, {0, 0, 0, 0}}}}};
  st.study_tf = {{{150, {0, 0, 0, 0}}, {220, {0.9f, 0.7f, 0.3f, 0.5f}}, {280, {1, 1, 1, 0}}}};
  return st;
}

constexpr Fusion kNine[] = {Fusion::PF_OPP,  Fusion::PF_MPP, Fusion::PGF_OPP,
                            Fusion::PGF_MPP, Fusion::MF_OPP, Fusion::MF_MPP,
                            Fusion::SF_MPP,  Fusion::CF_OPP, Fusion::CF_MPP};

// Mean |difference| over every channel of two images of one size.
double mean_diff(const Image& a, const Image& b) {
  double d = 0;
  for (size_t i = 0; i < a.rgba.size(); ++i) d += std::fabs(a.rgba[i] - b.rgba[i]);
  return d / double(a.rgba.size());
}

// The same grid with `pad` more voxels on every side (its voxel 0 sits pad voxels lower).
Grid padded(Grid g, int pad) {
  for (int a = 0; a < 3; ++a) {
    g.dims[a] += 2 * pad;
    for (int r = 0; r < 3; ++r) g.affine[4 * r + 3] -= pad * g.affine[4 * r + a];
  }
  return g;
}

}  // namespace

// A channel on a padded grid (its voxels the reference's, two voxels further out) renders as
// the same channel on the reference grid: the own-voxel map and the box test add nothing
// but rounding, and the gradients differ only where the reference's clamp at its faces.
TEST(RenderOwnGrids, PaddedChannelRendersAsOnTheReferenceGrid) {
  auto device = Device::open();
  const Grid ref = centred({40, 40, 40}, {1, 1, 1}, 0);
  const Volume a = sample(ref, 0, "a"), b = sample(ref, 1, "b");
  const Volume b_pad = sample(padded(ref, 2), 1, "b");
  VolumeRenderer one(device, ref, std::vector<Volume>{a, b});
  VolumeRenderer own(device, ref, std::vector<Volume>{a, b_pad});
  EXPECT_FALSE(one.own_grids());
  ASSERT_TRUE(own.own_grids());
  for (Fusion f : {Fusion::PF_OPP, Fusion::MF_MPP, Fusion::SF_MPP, Fusion::PGF_OPP}) {
    SCOPED_TRACE(fusion_name(f));
    RenderSettings st = view(f);
    const Image x = one.render(st), y = own.render(st);
    EXPECT_EQ(own.last_stats().packet, one.last_stats().packet);
    expect_close(y, x);
    EXPECT_LT(mean_diff(x, y), 0.05 / 255);
  }
}

// Both channels on their own turned, rescaled grids (neither the reference grid): each of the
// nine methods renders within a mean of 2/255 of the same object sampled on the reference
// grid, the difference being the two grids' own trilinear interpolation of the object.
TEST(RenderOwnGrids, TurnedRescaledChannelsRenderWithin2Of255OfOneGrid) {
  auto device = Device::open();
  const Grid ref = centred({40, 40, 40}, {1, 1, 1}, 0);
  VolumeRenderer one(device, ref, std::vector<Volume>{sample(ref, 0, "a"), sample(ref, 1, "b")});
  const Grid ga = centred({48, 44, 46}, {0.9, 0.95, 1.0}, -15);
  const Grid gb = centred({60, 60, 60}, {1.2, 1.2, 1.2}, 20);
  VolumeRenderer own(device, ref, std::vector<Volume>{sample(ga, 0, "a"), sample(gb, 1, "b")});
  ASSERT_TRUE(own.own_grids());
  for (Fusion f : kNine) {
    SCOPED_TRACE(fusion_name(f));
    const RenderSettings st = view(f);
    const Image x = one.render(st), y = own.render(st);
    ASSERT_FALSE(test::blank(x)) << "a blank picture proves nothing";
    const double d = mean_diff(x, y);
    std::printf("%-8s mean difference %.2f/255\n", fusion_name(f), d * 255);
    EXPECT_LT(d, 2.0 / 255);
  }
  // The control: channel b's header moved 8 mm (its voxels unchanged) is seen to move.
  Grid moved = gb;
  moved.affine[3] += 8;
  Volume b_moved = sample(gb, 1, "b");
  b_moved.grid = moved;
  VolumeRenderer off(device, ref, std::vector<Volume>{sample(ga, 0, "a"), b_moved});
  for (Fusion f : {Fusion::PF_OPP, Fusion::MF_MPP}) {
    const RenderSettings st = view(f);
    const double d = mean_diff(one.render(st), off.render(st));
    std::printf("%-8s moved 8 mm: mean difference %.2f/255\n", fusion_name(f), d * 255);
    EXPECT_GT(d, 2.0 / 255) << fusion_name(f);
  }
}

// The device's own-grid variants (the packet kernel, the one-ray kernel, gradients on the
// fly, the norm's gradient) against the scalar reference's, under the declared tolerance;
// a channel's part outside its own box reads 0.
TEST(RenderOwnGrids, DeviceMatchesReferenceOnOwnGrids) {
  auto device = Device::open();
  const Grid ref = centred({36, 34, 30}, {1, 1, 1.2}, 0);
  // b covers only a turned slab of the reference box (as a field map does).
  const std::vector<Volume> vols = {sample(centred({40, 42, 38}, {0.9, 0.9, 1}, 10), 0, "a"),
                                    sample(centred({50, 50, 12}, {1.1, 1.1, 1.5}, 25), 1, "b")};
  VolumeRenderer own(device, ref, vols);
  ASSERT_TRUE(own.own_grids());
  struct Case {
    Fusion f;
    bool otf, norm;
    int packet;
  };
  const Case cases[] = {{Fusion::PF_OPP, false, false, -1}, {Fusion::MF_OPP, false, false, -1},
                        {Fusion::CF_MPP, false, false, -1}, {Fusion::PGF_MPP, false, false, -1},
                        {Fusion::SF_MPP, false, false, 0},  {Fusion::CF_OPP, true, false, 0},
                        {Fusion::PF_MPP, false, true, 0}};
  for (const Case& c : cases) {
    SCOPED_TRACE(std::string(fusion_name(c.f)) + (c.otf ? " on the fly" : "") +
                 (c.norm ? " norm" : "") + (c.packet ? " packets" : " one ray"));
    RenderSettings st = view(c.f);
    st.gradient_on_the_fly = c.otf;
    st.gradient_of_norm = c.norm;
    st.packet = c.packet;
    const Image dev = own.render(st);
    EXPECT_EQ(own.last_stats().packet > 0, c.packet != 0);
    RenderStats rs;
    const Image ref_img = render_reference(ref, vols, st, &rs);
    expect_close(dev, ref_img);
    // Empty-space skipping on the reference grid from the channels' own bricks leaves out
    // only transparent samples: without it the frame is the same and takes the reference's.
    const long long skipped = own.last_stats().samples;
    st.skip_empty = false;
    const Image all = own.render(st);
    EXPECT_EQ(own.last_stats().samples, rs.samples);
    EXPECT_LE(skipped, rs.samples);
    EXPECT_LT(test::max_diff(all, dev), 1e-5);
  }
}

// What the own-grid renderer does not take: the material modes (probabilities lie on one
// grid) and 3D images; each a one-line error.
TEST(RenderOwnGrids, MaterialModesAndImagesRefused) {
  auto device = Device::open();
  const Grid ref = centred({20, 20, 20}, {2, 2, 2}, 0);
  VolumeRenderer own(
      device, ref,
      std::vector<Volume>{sample(ref, 0, "a"),
                          sample(centred({24, 24, 24}, {1.8, 1.8, 1.8}, 30), 1, "b")});
  RenderSettings st = view(Fusion::Composed);
  st.materials = {Material{{1, 0, 0}, 0.5f}, Material{{0, 1, 0}, 0.5f}};
  const std::string m = test::error_of([&] { own.render(st); });
  EXPECT_NE(m.find("reads probabilities, which must lie on one grid"), std::string::npos) << m;
  st = view(Fusion::PF_OPP);
  st.sampling = Sampling::Images;
  const std::string i = test::error_of([&] { own.render(st); });
  EXPECT_NE(i.find("volumes on their own grids sample buffers"), std::string::npos) << i;
}
