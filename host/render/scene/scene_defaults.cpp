// Scene defaults: the materials of named tissues and others, a channel's transfer function,
// and the cameras of a turntable.
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "voxfuse/material.hpp"
#include "voxfuse/resample.hpp"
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

void grade_opacities_by_depth(const Grid& g, const float* planar, int count,
                              const std::vector<bool>& graded, std::vector<Material>* mats) {
  std::vector<int> which;
  for (int k = 0; k < count; ++k)
    if (graded[k]) which.push_back(k);
  if (which.size() < 2) return;
  const int64_t G = g.voxels(), nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  // Distance from outside the region (sum of probabilities >= 0.5), breadth first.
  std::vector<int32_t> depth(G, -1);
  std::vector<int64_t> front, next;
  for (int64_t i = 0; i < G; ++i) {
    float sum = 0;
    for (int k = 0; k < count; ++k) sum += std::isfinite(planar[k * G + i]) ? planar[k * G + i] : 0;
    if (sum < 0.5f) {
      depth[i] = 0;
      front.push_back(i);
    }
  }
  // The grid's faces count as outside too.
  for (int64_t z = 0; z < nz; ++z)
    for (int64_t y = 0; y < ny; ++y)
      for (int64_t x = 0; x < nx; ++x) {
        const int64_t i = x + nx * (y + ny * z);
        if (depth[i] < 0 &&
            (x == 0 || y == 0 || z == 0 || x == nx - 1 || y == ny - 1 || z == nz - 1)) {
          depth[i] = 1;
          next.push_back(i);
        }
      }
  const int64_t step[3] = {1, nx, nx * ny};
  for (int32_t d = 1; !front.empty() || !next.empty(); ++d) {
    for (int64_t i : front) {
      const int64_t c[3] = {i % nx, i / nx % ny, i / (nx * ny)}, n[3] = {nx, ny, nz};
      for (int a = 0; a < 3; ++a)
        for (int s = -1; s <= 1; s += 2) {
          if (c[a] + s < 0 || c[a] + s >= n[a]) continue;
          const int64_t j = i + s * step[a];
          if (depth[j] < 0) depth[j] = d, next.push_back(j);
        }
    }
    front.swap(next);
    next.clear();
  }
  std::vector<std::pair<double, int>> mean;  // mean depth, material
  for (int k : which) {
    double sum = 0, w = 0;
    for (int64_t i = 0; i < G; ++i) {
      const float p = planar[k * G + i];
      if (std::isfinite(p) && p > 0) sum += double(p) * depth[i], w += p;
    }
    mean.emplace_back(w > 0 ? sum / w : 0.0, k);
  }
  std::stable_sort(mean.begin(), mean.end());  // outermost first
  const double n = double(mean.size() - 1);
  for (size_t r = 0; r < mean.size(); ++r)
    (*mats)[mean[r].second].opacity = float(0.02 * std::pow(15.0, double(r) / n));
}

TransferFunction default_transfer_function(const Volume& v, int k, const Grid* within) {
  std::vector<float> f = v.to_float();
  if (within && !(grid_difference(*within, v.grid) <= 1e-3)) {
    // The voxels outside within's box are left out (as 0, dropped below).
    const auto m = reference_to_source(v.grid, *within);  // v's voxels -> within's voxels
    for (int64_t z = 0; z < v.grid.dims[2]; ++z)
      for (int64_t y = 0; y < v.grid.dims[1]; ++y)
        for (int64_t x = 0; x < v.grid.dims[0]; ++x) {
          bool inside = true;
          for (int a = 0; a < 3 && inside; ++a) {
            const double q = m[4 * a] * x + m[4 * a + 1] * y + m[4 * a + 2] * z + m[4 * a + 3];
            inside = q >= -0.5 && q <= within->dims[a] - 0.5;
          }
          if (!inside) f[size_t(v.grid.index(x, y, z))] = 0.0f;
        }
  }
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
