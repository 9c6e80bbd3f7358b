// Scene defaults: the materials of named tissues and others, a channel's transfer function,
// and the cameras of a turntable.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "voxfuse/material.hpp"
#include "voxfuse/scene.hpp"

namespace voxfuse {
namespace {

double wrap360(double a) {
  a = std::fmod(a, 360.0);
  return a < 0 ? a + 360.0 : a;
}

}  // namespace

Material default_material(const std::string& tissue, int k) {
  if (const Material* known = tissue_material(tissue)) return *known;
  const std::array<float, 3> palette[] = {{1, 0.3f, 0.2f}, {0.2f, 0.9f, 0.3f}, {0.3f, 0.5f, 1},
                                          {1, 0.9f, 0.3f}, {0.9f, 0.4f, 1},    {0.3f, 1, 1}};
  return {palette[k % 6], tissue == "background" ? 0.0f : 0.2f};
}

TransferFunction default_transfer_function(const Volume& v, int k) {
  std::vector<float> f = v.to_float();
  // Zeros (background) and non-finite voxels (NaN breaks the sort's ordering) are left out.
  f.erase(
      std::remove_if(f.begin(), f.end(), [](float x) { return x == 0.0f || !std::isfinite(x); }),
      f.end());
  if (f.empty()) f = {0, 1};
  std::sort(f.begin(), f.end());
  const float lo = f[f.size() / 2], hi = std::max(f[f.size() * 99 / 100], lo + 1e-3f);
  const std::array<float, 3> hue[] = {{1, 0.85f, 0.7f}, {0.3f, 1, 0.4f}, {0.35f, 0.5f, 1}};
  const auto& h = hue[k % 3];
  return {{{lo, {h[0], h[1], h[2], 0}}, {hi, {h[0], h[1], h[2], 0.2f}}}};
}

Camera turntable_camera(const Camera& c, int frame, int frames) {
  Camera out = c;
  if (frames <= 1) return out;
  const double turn = wrap360(360.0 * frame / frames);
  if (!c.look_at) {
    out.azimuth_deg = wrap360(c.azimuth_deg + turn);
    return out;
  }
  const double r = turn * M_PI / 180, cs = std::cos(r), sn = std::sin(r);
  const double dx = c.eye[0] - c.target[0], dy = c.eye[1] - c.target[1];
  out.eye[0] = c.target[0] + cs * dx - sn * dy;
  out.eye[1] = c.target[1] + sn * dx + cs * dy;
  const double ux = c.up[0], uy = c.up[1];
  out.up[0] = cs * ux - sn * uy;
  out.up[1] = sn * ux + cs * uy;
  return out;
}

}  // namespace voxfuse
