// Shared by the marching-cubes tests (test_surfaces.cpp, test_flying_edges.cpp): one device
// extractor per process, and the device-vs-reference comparison with its declared tolerances.
#pragma once

#include <gtest/gtest.h>

#include "test_util.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/surfaces.hpp"

namespace voxfuse::test {

// Declared tolerances, device vs reference: the same float formulas, possibly contracted into
// FMAs by the kernel compiler (and native_sqrt for the normal's length), so positions (mm)
// and normals agree to float rounding.
constexpr Tolerance kPosTol{1e-4, 1e-5};
constexpr Tolerance kNormalTol{1e-4, 0};

// The phantom on a small grid (40 x 36 x 48): its tissues' fractions as test surfaces.
inline Phantom small_phantom() {
  PhantomParams pp;
  pp.dims = {40, 36, 48};
  return make_phantom(pp);
}

inline MarchingCubes& mc() {
  static MarchingCubes m(Device::open());
  return m;
}

// Device and reference give the same triangles (indices equal) and the same vertices.
inline void expect_same(const Mesh& dev, const Mesh& ref) {
  ASSERT_EQ(dev.vertex_count(), ref.vertex_count());
  ASSERT_EQ(dev.indices, ref.indices) << "triangle lists differ";
  for (size_t i = 0; i < ref.positions.size(); ++i) {
    ASSERT_TRUE(kPosTol.ok(dev.positions[i], ref.positions[i]))
        << "vertex " << i / 3 << " axis " << i % 3 << ": device " << dev.positions[i]
        << " reference " << ref.positions[i];
    ASSERT_TRUE(kNormalTol.ok(dev.normals[i], ref.normals[i]))
        << "normal " << i / 3 << " axis " << i % 3 << ": device " << dev.normals[i] << " reference "
        << ref.normals[i];
  }
}

}  // namespace voxfuse::test
