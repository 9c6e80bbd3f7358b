// Helpers shared by the ray-caster tests: the declared device-vs-reference image tolerance
// and a grid maker.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "voxfuse/io.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse::test {

// Declared device-vs-reference tolerance: 2/255 per channel on at least 99% of the pixels
// (an OPP decision or argmax on a near tie may flip a few), and 0.5/255 on average.
constexpr double kPixelTol = 2.0 / 255, kMeanTol = 0.5 / 255, kPixelShare = 0.99;

inline Grid make_grid(std::array<int64_t, 3> dims, std::array<double, 3> spacing) {
  Grid g;
  g.dims = dims;
  g.spacing = spacing;
  g.affine = affine_from_spacing(spacing);
  return g;
}

// Device image against the reference image under the tolerance above; never a NaN.
inline void expect_close(const Image& dev, const Image& ref) {
  ASSERT_EQ(dev.width, ref.width);
  ASSERT_EQ(dev.height, ref.height);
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
