// Empty-space skipping on the host side: per-brick value ranges of the property volumes
// (once per renderer) and the occupancy of each brick under the current materials or
// transfer functions (per render; kernels/common/occupancy.h reads it).
#include <algorithm>
#include <cmath>

#include "render/raycast/raycast_setup.hpp"

namespace voxfuse::render_detail {

BrickRanges brick_ranges(const Grid& g, const float* planar, int props, int brick) {
  BrickRanges r;
  r.brick = brick;
  r.props = props;
  for (int a = 0; a < 3; ++a) r.bdims[a] = int((g.dims[a] + brick - 1) / brick);
  const size_t nb = size_t(r.bdims[0]) * r.bdims[1] * r.bdims[2];
  r.minmax.resize(size_t(props) * nb * 2);
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  for (int k = 0; k < props; ++k) {
    const float* vol = planar + size_t(k) * g.voxels();
    float* mm = &r.minmax[size_t(k) * nb * 2];
    for (size_t b = 0; b < nb; ++b) mm[2 * b] = HUGE_VALF, mm[2 * b + 1] = -HUGE_VALF;
    // Each voxel widens the brick it lies in and, as an apron, the neighbours whose samples
    // can read it (one voxel to the right, two to the left: see occupancy.h).
    for (int64_t z = 0; z < nz; ++z)
      for (int64_t y = 0; y < ny; ++y)
        for (int64_t x = 0; x < nx; ++x) {
          const float v = vol[x + nx * (y + ny * z)];
          const int64_t c[3] = {x, y, z};
          int lo[3], hi[3];
          for (int a = 0; a < 3; ++a) {
            lo[a] = int(std::max<int64_t>(c[a] - 2, 0) / brick);
            hi[a] = int(std::min<int64_t>((c[a] + 1) / brick, r.bdims[a] - 1));
          }
          for (int bz = lo[2]; bz <= hi[2]; ++bz)
            for (int by = lo[1]; by <= hi[1]; ++by)
              for (int bx = lo[0]; bx <= hi[0]; ++bx) {
                float* m = &mm[2 * (bx + size_t(r.bdims[0]) * (by + size_t(r.bdims[1]) * bz))];
                m[0] = std::min(m[0], v);
                m[1] = std::max(m[1], v);
              }
        }
  }
  return r;
}

namespace {

// Whether table `slot` has a non-zero opacity anywhere over values [lo, hi].
bool visible(const Setup& s, int slot, float lo, float hi) {
  const float r0 = s.params.tf_range[slot][0], scale = s.params.tf_range[slot][1];
  auto entry = [&](float v) {
    return std::clamp((v - r0) * scale, 0.0f, float(VF_TF_SIZE - 1));  // as vf_tf_lookup
  };
  // A lookup at x blends entries floor(x) and floor(x) + 1, the latter only when x > floor(x).
  const int a = int(std::floor(entry(lo))), b = int(std::ceil(entry(hi)));
  for (int e = a; e <= b; ++e)
    if (s.tf[(size_t(slot) * VF_TF_SIZE + e) * 4 + 3] > 0) return true;
  return false;
}

}  // namespace

std::vector<uint8_t> occupancy(const BrickRanges& r, Setup& s) {
  const size_t nb = size_t(r.bdims[0]) * r.bdims[1] * r.bdims[2];
  std::vector<uint8_t> occ(nb, 0);
  const bool material = s.density;
  const int f = s.params.fusion;
  const bool study_tf = fusion_info(Fusion(f)).study_tf;
  if (f == VF_FUSION_ISO) {
    // A surface passes through a brick whose range of some p_k holds iso. Two consecutive
    // samples with a crossing between them lie in that brick or its 26 neighbours, and a
    // ray resuming after a skip re-reads the sample before it, so the neighbours of such
    // bricks are occupied too: the image is the same as without skipping.
    std::vector<uint8_t> spans(nb, 0);
    for (size_t b = 0; b < nb; ++b)
      for (int k = 0; k < s.slots && !spans[b]; ++k) {
        const float* m = &r.minmax[(size_t(s.params.active[k]) * nb + b) * 2];
        spans[b] = m[0] <= s.params.iso && m[1] >= s.params.iso;
      }
    const int bx = r.bdims[0], by = r.bdims[1], bz = r.bdims[2];
    for (int z = 0; z < bz; ++z)
      for (int y = 0; y < by; ++y)
        for (int x = 0; x < bx; ++x) {
          if (!spans[x + size_t(bx) * (y + size_t(by) * z)]) continue;
          for (int c = std::max(z - 1, 0); c <= std::min(z + 1, bz - 1); ++c)
            for (int b = std::max(y - 1, 0); b <= std::min(y + 1, by - 1); ++b)
              for (int a = std::max(x - 1, 0); a <= std::min(x + 1, bx - 1); ++a)
                occ[a + size_t(bx) * (b + size_t(by) * c)] = 1;
        }
  }
  for (size_t b = 0; b < nb && f != VF_FUSION_ISO; ++b) {
    float lo = HUGE_VALF, hi = -HUGE_VALF;
    for (int k = 0; k < s.slots && !occ[b]; ++k) {
      const float* m = &r.minmax[(size_t(s.params.active[k]) * nb + b) * 2];
      lo = std::min(lo, m[0]);
      hi = std::max(hi, m[1]);
      // A material is visible where its probability is non-zero (alpha_k > 0 for slots);
      // a channel where its TF has opacity over the brick's values.
      occ[b] = material ? m[1] > 0 : (!study_tf && visible(s, k, m[0], m[1]));
    }
    // The MPP property fusions' fused value stays within the channels' joint range.
    if (study_tf && !occ[b]) occ[b] = visible(s, VF_TF_GLOBAL, lo, hi);
  }
  s.params.brick = r.brick;
  // The box around the occupied bricks (empty when none is), clipped to the voxel box.
  int lo[3] = {r.bdims[0], r.bdims[1], r.bdims[2]}, hi[3] = {-1, -1, -1};
  for (int z = 0; z < r.bdims[2]; ++z)
    for (int y = 0; y < r.bdims[1]; ++y)
      for (int x = 0; x < r.bdims[0]; ++x)
        if (occ[x + size_t(r.bdims[0]) * (y + size_t(r.bdims[1]) * z)]) {
          const int c[3] = {x, y, z};
          for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], c[a]), hi[a] = std::max(hi[a], c[a]);
        }
  for (int a = 0; a < 3; ++a) {
    s.params.bdims[a] = r.bdims[a];
    const float n = float(s.params.dims[a]);
    s.params.occ_lo[a] = lo[a] == 0 ? -0.5f : float(lo[a] * r.brick);
    s.params.occ_hi[a] = std::min(float((hi[a] + 1) * r.brick), n - 0.5f);
  }
  return occ;
}

}  // namespace voxfuse::render_detail
