// Small grids and volumes for the study, grid and resampling tests.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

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

}  // namespace voxfuse::test
