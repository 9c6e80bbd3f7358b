// Slice colouring (kernels/slices.cl) against its scalar reference and analytic truth.
#include <gtest/gtest.h>

#include <random>

#include "test_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/slices.hpp"

using namespace voxfuse;

namespace {

// Declared tolerance: float math on both sides, different evaluation order only.
constexpr test::Tolerance kTol{1e-5, 1e-5};

Grid small_grid() {
  Grid g;
  g.dims = {17, 13, 9};
  g.spacing = {0.7, 0.7, 2.1};  // anisotropic, like CT
  g.affine = affine_from_spacing(g.spacing);
  return g;
}

void expect_same(const Image& a, const Image& b) {
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  for (size_t i = 0; i < a.rgba.size(); ++i)
    ASSERT_TRUE(kTol.ok(a.rgba[i], b.rgba[i]))
        << "pixel " << (i / 4) % a.width << "," << (i / 4) / a.width << " channel " << i % 4
        << ": device " << a.rgba[i] << " reference " << b.rgba[i];
}

}  // namespace

TEST(Slices, DeviceMatchesReferenceOnEveryAxis) {
  const Grid g = small_grid();
  const int K = 3;
  std::vector<float> planar(g.voxels() * K);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& v : planar) v = u(rng);
  SliceStyle s;
  s.colours = {{1, 0, 0}, {0, 1, 0}, {0, 0.5f, 1}};
  s.windows = {{0, 1}, {0.2f, 0.8f}, {1, 0}};  // a reversed window too
  SliceRenderer r(Device::open(), g, planar, K);
  for (Axis a : {Axis::Axial, Axis::Coronal, Axis::Sagittal})
    for (float slice : {0.0f, 3.4f, 8.0f}) {
      SliceView v{a, slice, 0};
      SCOPED_TRACE(std::string(axis_name(a)) + " slice " + std::to_string(slice));
      expect_same(r.render(s, v), render_slice_reference(g, planar, K, s, v));
    }
}

TEST(Slices, LinearFieldIsReproducedExactlyAndAspectIsPhysical) {
  const Grid g = small_grid();
  std::vector<float> f(g.voxels());
  for (int z = 0; z < 9; ++z)
    for (int y = 0; y < 13; ++y)
      for (int x = 0; x < 17; ++x)
        f[g.index(x, y, z)] = 0.03f * x + 0.01f * y + 0.02f * z;  // stays in [0, 1]
  SliceStyle s{{{1, 1, 1}}, {{0, 1}}};
  SliceView v{Axis::Coronal, 6, 0.7};  // pixel = in-plane spacing: x 1:1, z 3 pixels per voxel
  const Image img = SliceRenderer(Device::open(), g, f, 1).render(s, v);
  EXPECT_EQ(img.width, 17);
  EXPECT_EQ(img.height, 27);
  // Trilinear interpolation of a linear field is exact (inside the clamped border).
  for (int py = 2; py < img.height - 2; ++py)
    for (int px = 0; px < img.width; ++px) {
      const double x = px, z = 9.0 - (py + 0.5) / 3.0 - 0.5;
      const double want = 0.03 * x + 0.01 * 6 + 0.02 * z;
      ASSERT_NEAR(img.rgba[(py * img.width + px) * 4], want, 1e-5) << px << "," << py;
    }
}

TEST(Slices, RejectsStyleOfWrongSize) {
  const Grid g = small_grid();
  std::vector<float> f(g.voxels() * 2, 0.5f);
  SliceStyle s{{{1, 1, 1}}, {{0, 1}}};
  EXPECT_THROW(render_slice_reference(g, f, 2, s, mid_slice(g, Axis::Axial)), Error);
  EXPECT_THROW(SliceRenderer(Device::open(), g, std::vector<float>(5), 2), Error);
}

TEST(Slices, TilesAndLegendKeepTilePixels) {
  Image a, b;
  a.width = 3;
  a.height = 2;
  a.rgba.assign(24, 1.0f);
  b.width = 2;
  b.height = 4;
  b.rgba.assign(32, 0.5f);
  const Image t = tile_images({a, b}, 2, 1);
  EXPECT_EQ(t.width, 1 + 3 + 1 + 2 + 1);
  EXPECT_EQ(t.height, 1 + 4 + 1);
  EXPECT_EQ(t.rgba[((1 + 1) * t.width + 1) * 4], 1.0f);  // a, offset by gap and centring
  EXPECT_EQ(t.rgba[((1 + 0) * t.width + 5) * 4], 0.5f);  // b
  const Image l = add_legend(t, {"fat"}, {{{1, 0, 0}}});
  EXPECT_GT(l.height, t.height);
  EXPECT_EQ(l.rgba[((1 + 1) * l.width + 1) * 4], 1.0f);
}

// Non-finite voxels show as 0 (a warning counts them): the same slices as with zeros there.
TEST(BadInput, NonFiniteVoxelsShowAsZeroWithoutNanPixels) {
  const Grid g = small_grid();
  std::vector<float> planar(g.voxels() * 2);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  for (auto& v : planar) v = u(rng);
  std::vector<float> zero = planar;
  for (size_t i = 0; i < planar.size(); i += 11) {
    planar[i] = i % 2 ? NAN : -INFINITY;
    zero[i] = 0;
  }
  SliceStyle s;
  s.colours = {{1, 0, 0}, {0, 1, 0}};
  s.windows = {{0, 1}, {0, 1}};
  auto d = Device::open();
  SliceRenderer bad(d, g, planar, 2), good(d, g, zero, 2);
  for (Axis a : {Axis::Axial, Axis::Coronal, Axis::Sagittal}) {
    const SliceView v{a, 3.4f, 0};
    const Image got = bad.render(s, v);
    for (float x : got.rgba) ASSERT_TRUE(std::isfinite(x));
    EXPECT_EQ(got.rgba, good.render(s, v).rgba) << axis_name(a);
  }
}
