// Property volumes on their own grids for the ray caster: their layout in one buffer, the
// per-slot parameters the kernels read through common/raycast_shared.h's vf_own_* functions,
// and empty-space skipping on the reference grid from each volume's own bricks.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "render/raycast/raycast_setup.hpp"
#include "voxfuse/affine.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/resample.hpp"

namespace voxfuse::render_detail {

OwnGrids own_grids(const Grid& reference, const std::vector<Grid>& grids) {
  OwnGrids o;
  o.grids = grids;
  for (const Grid& g : grids) {
    if (const char* fault = affine_fault(g.affine))
      throw Error(std::string("render: a volume's affine ") + fault);
    o.at.push_back(o.values);
    o.r2o.push_back(reference_to_source(reference, g));
    o.values += g.voxels();
    // Whether the reference box's corners (the outer voxels' centres +-0.5, where rays are
    // clipped) lie inside this volume's box, up to rounding (a sample there reads the edge
    // voxel instead of 0).
    bool covers = true;
    for (int c = 0; c < 8; ++c) {
      double x[3];
      for (int a = 0; a < 3; ++a) x[a] = (c >> a & 1) ? reference.dims[a] - 0.5 : -0.5;
      const auto& m = o.r2o.back();
      for (int a = 0; a < 3; ++a) {
        const double q = m[4 * a] * x[0] + m[4 * a + 1] * x[1] + m[4 * a + 2] * x[2] + m[4 * a + 3];
        covers = covers && q >= -0.5 - 1e-4 && q <= g.dims[a] - 0.5 + 1e-4;
      }
    }
    o.covers.push_back(covers);
    o.on_reference.push_back(grid_difference(reference, g) <= 1e-3);
  }
  if (const char* fault = affine_fault(reference.affine))
    throw Error(std::string("render: the reference grid's affine ") + fault);
  if (o.values >= (int64_t(1) << 31))
    throw Error("render: volumes on their own grids hold " + std::to_string(o.values) +
                " voxels, more than 2^31 - 1");
  return o;
}

void set_own_grids(const OwnGrids& own, Setup& s) {
  RaycastParams& p = s.params;
  if (p.fusion <= VF_FUSION_CLASS || p.fusion == VF_FUSION_ISO)
    throw Error(std::string("render: mode ") + fusion_name(Fusion(p.fusion)) +
                " reads probabilities, which must lie on one grid");
  p.own_grids = 1;
  for (int k = 0; k < s.slots; ++k) {
    const int v = p.active[k];
    for (int a = 0; a < 3; ++a) p.own_dims[k][a] = static_cast<vf_int>(own.grids[v].dims[a]);
    p.own_at[k] = static_cast<vf_int>(own.at[v]);
    p.own_gat[k] = static_cast<vf_int>(own.at[v]);
    for (int i = 0; i < 12; ++i) p.own_r2o[k][i] = static_cast<float>(own.r2o[v][i]);
    p.own_dims[k][3] = own.on_reference[v] ? 2 : own.covers[v] ? 1 : 0;
  }
  if (s.grads > 0 && p.grad_field == VF_GFIELD_NORM && !p.grad_otf) {
    p.grad_otf = 1;
    s.otf = true;
    s.options += " -D VF_GRAD_OTF=1";
  }
  s.options += " -D VF_OWN_GRIDS=1";
}

RaycastParams own_volume_params(const RaycastParams& p, const OwnGrids& own, int k) {
  RaycastParams q = p;
  for (int a = 0; a < 3; ++a) q.dims[a] = static_cast<vf_int>(own.grids[k].dims[a]);
  grid_transforms(own.grids[k], q);
  return q;
}

namespace {

struct OwnCells {
  std::array<int, 3> dims;
  std::vector<float> minmax;
};

// The value range of each cell of `cell` voxels a side over voxels cell * c .. cell * (c + 1)
// per axis (clamped to the grid): the corners a trilinear sample in the cell reads.
OwnCells own_cells(const Grid& g, const float* vol, int cell) {
  OwnCells r;
  for (int a = 0; a < 3; ++a) r.dims[a] = int((g.dims[a] + cell - 1) / cell);
  r.minmax.resize(size_t(r.dims[0]) * r.dims[1] * r.dims[2] * 2);
  const int64_t nx = g.dims[0], ny = g.dims[1], nz = g.dims[2];
  for (int cz = 0; cz < r.dims[2]; ++cz)
    for (int cy = 0; cy < r.dims[1]; ++cy)
      for (int cx = 0; cx < r.dims[0]; ++cx) {
        float lo = HUGE_VALF, hi = -HUGE_VALF;
        for (int64_t z = int64_t(cz) * cell; z <= std::min<int64_t>((cz + 1) * cell, nz - 1); ++z)
          for (int64_t y = int64_t(cy) * cell; y <= std::min<int64_t>((cy + 1) * cell, ny - 1); ++y)
            for (int64_t x = int64_t(cx) * cell; x <= std::min<int64_t>((cx + 1) * cell, nx - 1);
                 ++x) {
              const float v = vol[x + nx * (y + ny * z)];
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
        float* m = &r.minmax[2 * (cx + size_t(r.dims[0]) * (cy + size_t(r.dims[1]) * cz))];
        m[0] = lo;
        m[1] = hi;
      }
  return r;
}

}  // namespace

BrickRanges own_brick_ranges(const Grid& reference, const OwnGrids& own, const float* values,
                             int brick) {
  BrickRanges r;
  r.brick = brick;
  r.props = int(own.grids.size());
  for (int a = 0; a < 3; ++a) r.bdims[a] = int((reference.dims[a] + brick - 1) / brick);
  const size_t nb = size_t(r.bdims[0]) * r.bdims[1] * r.bdims[2];
  r.minmax.assign(size_t(r.props) * nb * 2, 0.0f);
  for (int k = 0; k < r.props; ++k) {
    const Grid& g = own.grids[k];
    // Per own voxel the range of the eight corners a sample in its cell reads (it and the
    // next one up each way), so that a reference brick's footprint holds what its samples
    // read and no more.
    const int cell = 1;
    const OwnCells mine = own_cells(g, values + own.at[k], cell);
    const auto& m = own.r2o[k];
    float* out = &r.minmax[size_t(k) * nb * 2];
    for (int bz = 0; bz < r.bdims[2]; ++bz)
      for (int by = 0; by < r.bdims[1]; ++by)
        for (int bx = 0; bx < r.bdims[0]; ++bx) {
          // The reference positions a sample in this brick may have (the first brick's
          // reach -0.5; a little to spare for the kernel's rounding, which may take a
          // sample by a face for the brick before: the cells hold the voxel after theirs),
          // through the reference-to-own map: their box in own voxels.
          const int b[3] = {bx, by, bz};
          double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
          for (int c = 0; c < 8; ++c) {
            double x[3];
            for (int a = 0; a < 3; ++a)
              x[a] = (c >> a & 1) ? double(b[a] + 1) * brick + 0.01
                                  : double(b[a]) * brick - (b[a] == 0 ? 0.5 : 0.01);
            for (int a = 0; a < 3; ++a) {
              const double q =
                  m[4 * a] * x[0] + m[4 * a + 1] * x[1] + m[4 * a + 2] * x[2] + m[4 * a + 3];
              lo[a] = std::min(lo[a], q);
              hi[a] = std::max(hi[a], q);
            }
          }
          float vlo = HUGE_VALF, vhi = -HUGE_VALF;
          bool outside = false, overlap = true;
          int olo[3], ohi[3];
          for (int a = 0; a < 3; ++a) {
            const double n = double(g.dims[a]);
            outside = outside || lo[a] < -0.5 || hi[a] > n - 0.5;
            overlap = overlap && hi[a] >= -0.5 && lo[a] <= n - 0.5;
            olo[a] = int(std::clamp(lo[a], 0.0, n - 1) / cell);
            ohi[a] = int(std::clamp(hi[a], 0.0, n - 1) / cell);
          }
          for (int z = olo[2]; overlap && z <= ohi[2]; ++z)
            for (int y = olo[1]; y <= ohi[1]; ++y)
              for (int x = olo[0]; x <= ohi[0]; ++x) {
                const float* mm =
                    &mine.minmax[2 * (x + size_t(mine.dims[0]) * (y + size_t(mine.dims[1]) * z))];
                vlo = std::min(vlo, mm[0]);
                vhi = std::max(vhi, mm[1]);
              }
          if (outside) vlo = std::min(vlo, 0.0f), vhi = std::max(vhi, 0.0f);
          float* o = &out[2 * (bx + size_t(r.bdims[0]) * (by + size_t(r.bdims[1]) * bz))];
          o[0] = vlo;
          o[1] = vhi;
        }
  }
  return r;
}

}  // namespace voxfuse::render_detail
