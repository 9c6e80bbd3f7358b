// Affine algebra on 4x4 row-major voxel-to-world matrices: products, inverses, points, boxes.
#include "voxfuse/affine.hpp"

#include <algorithm>
#include <cmath>

#include "voxfuse/errors.hpp"

namespace voxfuse {

Affine affine_multiply(const Affine& a, const Affine& b) {
  Affine r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a[i * 4 + k] * b[k * 4 + j];
      r[i * 4 + j] = s;
    }
  return r;
}

// The 3x3 part inverted by cofactors, the translation by -A^-1 t.
Affine affine_inverse(const Affine& a) {
  auto m = [&](int i, int j) { return a[i * 4 + j]; };
  const double det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) -
                     m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0)) +
                     m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
  if (!std::isfinite(det) || det == 0) throw Error("affine: singular matrix, no inverse");
  Affine r{};
  r[0] = (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) / det;
  r[1] = (m(0, 2) * m(2, 1) - m(0, 1) * m(2, 2)) / det;
  r[2] = (m(0, 1) * m(1, 2) - m(0, 2) * m(1, 1)) / det;
  r[4] = (m(1, 2) * m(2, 0) - m(1, 0) * m(2, 2)) / det;
  r[5] = (m(0, 0) * m(2, 2) - m(0, 2) * m(2, 0)) / det;
  r[6] = (m(0, 2) * m(1, 0) - m(0, 0) * m(1, 2)) / det;
  r[8] = (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0)) / det;
  r[9] = (m(0, 1) * m(2, 0) - m(0, 0) * m(2, 1)) / det;
  r[10] = (m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0)) / det;
  for (int i = 0; i < 3; ++i)
    r[i * 4 + 3] = -(r[i * 4] * m(0, 3) + r[i * 4 + 1] * m(1, 3) + r[i * 4 + 2] * m(2, 3));
  r[15] = 1;
  return r;
}

std::array<double, 3> affine_apply(const Affine& m, const std::array<double, 3>& p) {
  std::array<double, 3> r{};
  for (int i = 0; i < 3; ++i)
    r[i] = m[i * 4] * p[0] + m[i * 4 + 1] * p[1] + m[i * 4 + 2] * p[2] + m[i * 4 + 3];
  return r;
}

std::array<std::array<double, 3>, 2> world_box(const Grid& g) {
  std::array<std::array<double, 3>, 2> box;
  box[0].fill(INFINITY);
  box[1].fill(-INFINITY);
  for (int c = 0; c < 8; ++c) {
    const std::array<double, 3> w =
        g.world(c & 1 ? double(g.dims[0]) - 0.5 : -0.5, c & 2 ? double(g.dims[1]) - 0.5 : -0.5,
                c & 4 ? double(g.dims[2]) - 0.5 : -0.5);
    for (int a = 0; a < 3; ++a)
      box[0][a] = std::min(box[0][a], w[a]), box[1][a] = std::max(box[1][a], w[a]);
  }
  return box;
}

}  // namespace voxfuse
