// Helpers shared by the ray-caster tests: the declared device-vs-reference image tolerance,
// a grid maker and the small blob volumes the tests render.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "grid_test_util.hpp"
#include "voxfuse/io.hpp"
#include "voxfuse/render.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse::test {

// Declared device-vs-reference tolerance: 2/255 per channel on at least 99% of the pixels
// (an OPP decision or argmax on a near tie may flip a few), and 0.5/255 on average.
constexpr double kPixelTol = 2.0 / 255, kMeanTol = 0.5 / 255, kPixelShare = 0.99;

// The small oblique view the ray-caster tests render: width x height pixels, the orbit camera
// at azimuth 35 and elevation 20 degrees, everything else the defaults.
inline RenderSettings small_view(int width = 40, int height = 32) {
  RenderSettings st;
  st.width = width;
  st.height = height;
  st.camera.azimuth_deg = 35;
  st.camera.elevation_deg = 20;
  return st;
}

// K smooth overlapping blobs (probability-like, in [0, 1]) on an anisotropic grid rotated by
// 0.3 rad about z and shifted; `radius` 7.5 instead of 5.5 makes them reach the volume's
// faces, so that rays also sample the clamped border.
struct Blobs {
  Grid grid;
  std::vector<float> planar;
  int K;
};
inline Blobs blob_scene(int K, double radius = 5.5) {
  Blobs s{grid_of({22, 18, 14}, {0.9, 1.1, 1.6}), {}, K};
  const double c = std::cos(0.3), sn = std::sin(0.3);
  s.grid.affine = {0.9 * c, -1.1 * sn, 0, -4, 0.9 * sn, 1.1 * c, 0, 2, 0, 0, 1.6, 1, 0, 0, 0, 1};
  s.planar.resize(s.grid.voxels() * K);
  for (int k = 0; k < K; ++k)
    for (int z = 0; z < 14; ++z)
      for (int y = 0; y < 18; ++y)
        for (int x = 0; x < 22; ++x) {
          const double dx = x - (6 + 4.5 * k), dy = y - (7 + 2.0 * k), dz = z - 7;
          const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
          s.planar[k * s.grid.voxels() + s.grid.index(x, y, z)] =
              float(std::clamp(radius - r, 0.0, 1.0) * (0.6 + 0.4 * std::sin(0.5 * x + k)));
        }
  return s;
}

// The largest per-channel difference between two images of one size.
inline double max_diff(const Image& a, const Image& b) {
  double d = 0;
  for (size_t i = 0; i < a.rgba.size(); ++i)
    d = std::max(d, double(std::fabs(a.rgba[i] - b.rgba[i])));
  return d;
}

// Whether img shows nothing but the background: no ray's opacity reached depth_alpha (every
// depth infinite) and every pixel is the same colour. A comparison of two such frames proves
// nothing. (A single pixel is one colour; its depth tells.)
inline bool blank(const Image& img) {
  for (float z : img.depth)
    if (std::isfinite(z)) return false;
  for (size_t i = 4; i < img.rgba.size(); ++i)
    if (!(img.rgba[i] == img.rgba[i % 4])) return false;
  return true;
}

// Device image against the reference image under the tolerance above; never a NaN, and not
// two blank frames (a comparison that cannot fail).
inline void expect_close(const Image& dev, const Image& ref) {
  ASSERT_EQ(dev.width, ref.width);
  ASSERT_EQ(dev.height, ref.height);
  ASSERT_FALSE(blank(dev) && blank(ref))
      << "both images are one colour (background only): the comparison would pass vacuously";
  size_t bad = 0, worst = 0;
  double sum = 0, worst_d = 0;
  for (size_t i = 0; i < dev.rgba.size(); ++i) {
    ASSERT_FALSE(std::isnan(dev.rgba[i])) << "NaN at pixel " << i / 4;
    const double d = std::fabs(dev.rgba[i] - ref.rgba[i]);
    sum += d;
    if (d > kPixelTol) ++bad;
    if (d > worst_d) worst_d = d, worst = i;
  }
  const size_t px = worst / 4;
  EXPECT_LE(bad, (1 - kPixelShare) * dev.rgba.size())
      << "worst pixel " << px % dev.width << "," << px / dev.width << " channel " << worst % 4
      << ": device " << dev.rgba[worst] << " reference " << ref.rgba[worst];
  EXPECT_LE(sum / dev.rgba.size(), kMeanTol);
}

}  // namespace voxfuse::test
