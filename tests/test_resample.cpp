// Tests for resampling onto a reference grid: the kernel against its scalar reference on
// rotated and rescaled grids (both interpolations), analytic cases (identity, linear fields,
// half-voxel shifts), the validity mask outside the source, and bad affines.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "grid_test_util.hpp"
#include "test_util.hpp"
#include "voxfuse/affine.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/resample.hpp"

using namespace voxfuse;
using voxfuse::test::error_of;
using voxfuse::test::grid_of;
using voxfuse::test::Tolerance;

namespace {

// Kernel vs reference: the same float code, compiled twice; contraction and sin() differ.
constexpr Tolerance kDeviceTol{1e-4, 1e-4};
// Voxel centres that land within float rounding of the source's box edge may flip.
constexpr double kValidityFlipFraction = 1e-3;

std::shared_ptr<Device> device() {
  static std::shared_ptr<Device> d = Device::open();
  return d;
}

// g turned by deg about the axis (1, 1, 1) / sqrt(3) through the world point c, then moved by t.
Grid turned(Grid g, double deg, std::array<double, 3> c, std::array<double, 3> t) {
  const double a = deg * M_PI / 180, co = std::cos(a), si = std::sin(a), u = 1 / std::sqrt(3.0);
  const double r[3][3] = {
      {co + u * u * (1 - co), u * u * (1 - co) - u * si, u * u * (1 - co) + u * si},
      {u * u * (1 - co) + u * si, co + u * u * (1 - co), u * u * (1 - co) - u * si},
      {u * u * (1 - co) - u * si, u * u * (1 - co) + u * si, co + u * u * (1 - co)}};
  Affine m{};
  for (int i = 0; i < 3; ++i) {
    double off = c[i] + t[i];
    for (int j = 0; j < 3; ++j) m[i * 4 + j] = r[i][j], off -= r[i][j] * c[j];
    m[i * 4 + 3] = off;
  }
  m[15] = 1;
  g.affine = affine_multiply(m, g.affine);
  return g;
}

Volume random_volume(const Grid& g, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 100);
  std::vector<float> v(size_t(g.voxels()));
  for (float& x : v) x = u(rng);
  Volume vol = Volume::from_float(g, v);
  vol.source = "random.nii";
  return vol;
}

const float* values(const Resampled& r) {
  return reinterpret_cast<const float*>(r.values.bytes.data());
}

}  // namespace

TEST(Resample, DeviceMatchesReferenceOnRotatedRescaledGrid) {
  const Volume src = random_volume(grid_of({23, 19, 17}, {1.0, 1.2, 1.5}), 3);
  const Grid ref =
      turned(grid_of({30, 26, 21}, {0.8, 0.8, 0.9}), 25, {11, 11, 12}, {0.3, -0.7, 0.2});
  for (Interpolation m : {Interpolation::Trilinear, Interpolation::Sinc}) {
    const Resampled d = resample(*device(), src, ref, m), r = resample_reference(src, ref, m);
    ASSERT_EQ(d.valid.size(), size_t(ref.voxels()));
    EXPECT_EQ(d.values.grid.affine, ref.affine) << "the output carries the reference affine";
    int64_t inside = 0, flips = 0, bad = 0;
    for (size_t i = 0; i < d.valid.size(); ++i) {
      inside += r.valid[i];
      if (d.valid[i] != r.valid[i]) {
        ++flips;
        continue;
      }
      if (!kDeviceTol.ok(values(d)[i], values(r)[i])) ++bad;
      if (!r.valid[i] && values(d)[i] != 0.0f) ++bad;  // 0 outside
    }
    EXPECT_GT(inside, ref.voxels() / 4) << "the grids overlap";
    EXPECT_LT(inside, ref.voxels()) << "part of the reference lies outside";
    EXPECT_LE(flips, int64_t(kValidityFlipFraction * ref.voxels()));
    EXPECT_EQ(bad, 0) << "interpolation " << int(m);
  }
}

TEST(Resample, IdentityGridCopiesTheVolume) {
  const Volume src = random_volume(grid_of({9, 8, 7}, {1, 2, 3}), 5);
  const std::vector<float> want = src.to_float();
  for (Interpolation m : {Interpolation::Trilinear, Interpolation::Sinc}) {
    const Resampled d = resample(*device(), src, src.grid, m);
    for (size_t i = 0; i < want.size(); ++i) {
      ASSERT_EQ(d.valid[i], 1);
      ASSERT_NEAR(values(d)[i], want[i], 1e-3) << "voxel " << i << " interpolation " << int(m);
    }
  }
}

// A linear field of world position is reproduced by trilinear sampling wherever no tap is
// clamped, on any rotated grid; the sinc nearly so away from the edges.
TEST(Resample, LinearFieldReproducedOnTurnedGrid) {
  const Grid sg = grid_of({32, 30, 28}, {1.0, 1.1, 1.2});
  std::vector<float> v(size_t(sg.voxels()));
  auto field = [](const std::array<double, 3>& w) {
    return 10 + 2 * w[0] - 1.5 * w[1] + 0.5 * w[2];
  };
  for (int64_t z = 0; z < sg.dims[2]; ++z)
    for (int64_t y = 0; y < sg.dims[1]; ++y)
      for (int64_t x = 0; x < sg.dims[0]; ++x)
        v[size_t(sg.index(x, y, z))] = float(field(sg.world(double(x), double(y), double(z))));
  const Volume src = Volume::from_float(sg, v);
  const Grid ref = turned(grid_of({20, 20, 20}, {0.7, 0.7, 0.7}), 40, {7, 7, 7}, {8, 9, 10});
  const auto m = reference_to_source(ref, sg);
  // Normalised Lanczos-3 weights move a ramp by up to 0.02 voxel per axis (their first
  // moment): at most 0.02 times the sum over axes of the field's change per source voxel.
  const double kSincRampShift = 0.0200, kRampPerVoxel = 2 * 1.0 + 1.5 * 1.1 + 0.5 * 1.2;
  for (Interpolation method : {Interpolation::Trilinear, Interpolation::Sinc}) {
    const Resampled d = resample(*device(), src, ref, method);
    const int margin = method == Interpolation::Sinc ? 4 : 1;
    int64_t checked = 0;
    for (int64_t z = 0; z < ref.dims[2]; ++z)
      for (int64_t y = 0; y < ref.dims[1]; ++y)
        for (int64_t x = 0; x < ref.dims[0]; ++x) {
          bool deep = true;
          for (int a = 0; a < 3; ++a) {
            const double q = m[a * 4] * x + m[a * 4 + 1] * y + m[a * 4 + 2] * z + m[a * 4 + 3];
            deep = deep && q >= margin && q <= double(sg.dims[a] - 1 - margin);
          }
          if (!deep) continue;
          ++checked;
          const double want = field(ref.world(double(x), double(y), double(z)));
          ASSERT_NEAR(values(d)[ref.index(x, y, z)], want,
                      method == Interpolation::Sinc ? kSincRampShift * kRampPerVoxel + 2e-3 : 2e-3)
              << x << "," << y << "," << z;
        }
    EXPECT_GT(checked, 1000);
  }
}

TEST(Resample, HalfVoxelShiftAveragesNeighboursAndOutsideIsInvalid) {
  const Grid sg = grid_of({4, 1, 1}, {1, 1, 1});
  const Volume src = Volume::from_float(sg, {0, 10, 20, 40});
  Grid ref = sg;
  ref.dims = {7, 1, 1};
  ref.affine[3] = -1.5;  // reference voxel i sits at source x = i - 1.5
  const Resampled d = resample(*device(), src, ref);
  // The source's box is [-0.5, 3.5]: its edges are inside, clamped to the outer voxels.
  const std::vector<uint8_t> valid = {0, 1, 1, 1, 1, 1, 0};
  const std::vector<float> want = {0, 0, 5, 15, 30, 40, 0};
  EXPECT_EQ(d.valid, valid);
  for (int i = 0; i < 7; ++i) EXPECT_NEAR(values(d)[i], want[i], 1e-5) << i;
  const Resampled r = resample_reference(src, ref);
  EXPECT_EQ(r.valid, valid);
}

TEST(Resample, NonFiniteSourceValuesCountAsZero) {
  const Grid g = grid_of({2, 1, 1}, {1, 1, 1});
  const Volume src = Volume::from_float(g, {std::nanf(""), 4});
  Grid ref = g;
  ref.affine[0] = 0.5;  // three samples: 0, 0.5, 1
  ref.dims = {3, 1, 1};
  const Resampled d = resample(*device(), src, ref);
  EXPECT_FLOAT_EQ(values(d)[1], 2.0f);
  EXPECT_FALSE(std::isnan(values(d)[0]));
}

TEST(Resample, SingularAffineIsAnErrorNamingTheSource) {
  Volume src = random_volume(grid_of({3, 3, 3}, {1, 1, 1}), 1);
  src.grid.affine[5] = 0;
  EXPECT_NE(error_of([&] {
              resample(*device(), src, grid_of({3, 3, 3}, {1, 1, 1}));
            }).find("random.nii: resampling: its affine"),
            std::string::npos);
  EXPECT_EQ(error_of([] { parse_interpolation("cubic"); }),
            "interpolation: \"cubic\" (trilinear or sinc)");
}
