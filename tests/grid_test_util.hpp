// Small grids and volumes for the study, grid, resampling and own-grid rendering tests.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "voxfuse/affine.hpp"
#include "voxfuse/volume.hpp"

namespace voxfuse::test {

/// dims voxels of `spacing` mm, axis-aligned at the origin.
inline Grid grid_of(std::array<int64_t, 3> dims, std::array<double, 3> spacing) {
  Grid g;
  g.dims = dims;
  g.spacing = spacing;
  g.affine = affine_from_spacing(spacing);
  return g;
}

/// A u8 volume with values base + i on grid g.
inline Volume ramp(const Grid& g, float base, const std::string& source = "") {
  std::vector<float> v(size_t(g.voxels()));
  for (size_t i = 0; i < v.size(); ++i) v[i] = base + float(i);
  Volume vol = Volume::from_float_as(g, v, DataType::U8);
  vol.source = source;
  return vol;
}

// Two channels of an analytic head-like object in world space (mm): a ball of radius 19 with
// a core of radius 11 and a small offset ball, edges smoothed over a few mm (partial volume).
inline std::array<float, 2> object(const std::array<double, 3>& w) {
  auto inside = [](double r, double radius) { return 1 / (1 + std::exp((r - radius) / 1.0)); };
  const double r = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  const double rs = std::sqrt((w[0] - 9) * (w[0] - 9) + (w[1] + 4) * (w[1] + 4) + w[2] * w[2]);
  const double core = inside(r, 11), spot = inside(rs, 5) * (1 - core), rest = 1 - core - spot;
  return {float(100 * rest + 220 * core + 340 * spot), float(300 * rest + 120 * core + 210 * spot)};
}

// A grid of `dims` voxels of `mm` centred on the world origin, turned by deg about z then x.
inline Grid centred(std::array<int64_t, 3> dims, std::array<double, 3> mm, double deg) {
  Grid g;
  g.dims = dims;
  g.spacing = mm;
  const double a = deg * M_PI / 180, c = std::cos(a), s = std::sin(a);
  const Affine rz = {c, -s, 0, 0, s, c, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const Affine rx = {1, 0, 0, 0, 0, c, -s, 0, 0, s, c, 0, 0, 0, 0, 1};
  Affine scale = affine_from_spacing(mm);
  for (int i = 0; i < 3; ++i) scale[i * 4 + 3] = -mm[i] * double(dims[i] - 1) / 2;
  g.affine = affine_multiply(rx, affine_multiply(rz, scale));
  return g;
}

inline Volume sample(const Grid& g, int channel, const std::string& name) {
  std::vector<float> v(size_t(g.voxels()));
  for (int64_t z = 0; z < g.dims[2]; ++z)
    for (int64_t y = 0; y < g.dims[1]; ++y)
      for (int64_t x = 0; x < g.dims[0]; ++x)
        v[size_t(g.index(x, y, z))] = object(g.world(double(x), double(y), double(z)))[channel];
  Volume vol = Volume::from_float(g, v);
  vol.source = name;
  return vol;
}

}  // namespace voxfuse::test
