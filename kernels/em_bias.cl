/* The bias field's device work (see common/em_bias.h): em_bias_terms sums the Gauss-Newton
   gradient g and curvature h of each channel over cubic blocks of the box (the host fits the
   polynomial to the blocks), em_bias_apply recomputes the corrected channels from the
   uncorrected ones and the field.
   Compile-time: VF_N channels, VF_K classes, VF_BIAS_ORDER. */
#define vf_real float8
#include "common/em_bias.h"

/* One work item per block of VF_BIAS_BLOCK^3 box voxels: 2 VF_N sums (g then h per channel).
   A block's rows are one aligned vector of VF_BIAS_BLOCK (= 8) voxels each (box rows are
   padded to 16), so the voxel terms run on float8, like em_estep's. */
__kernel void em_bias_terms(__global const float* restrict x,    /* VF_N planes, corrected */
                            __global const float* restrict mask, /* 1 plane */
                            __global const float* restrict post, /* VF_K planes */
                            __constant float* mean,              /* VF_K x VF_N */
                            __constant float* precision,         /* VF_K x VF_N x VF_N */
                            __constant EmBias* bias, const int plane, const int guard,
                            const int4 box,    /* box dims x, y, z */
                            const int4 blocks, /* blocks along x, y, z */
                            __global float* restrict out) {
  const int id = get_global_id(0);
  if (id >= blocks.x * blocks.y * blocks.z) return;
  const int bx = id % blocks.x, by = (id / blocks.x) % blocks.y, bz = id / (blocks.x * blocks.y);
  float8 G[VF_N], H[VF_N];
  VF_UNROLL for (int c = 0; c < VF_N; ++c) G[c] = H[c] = 0.0f;
  const int y1 = min(box.y, (by + 1) * VF_BIAS_BLOCK), z1 = min(box.z, (bz + 1) * VF_BIAS_BLOCK);
  for (int k = bz * VF_BIAS_BLOCK; k < z1; ++k)
    for (int j = by * VF_BIAS_BLOCK; j < y1; ++j) {
      const long v = guard + bx * VF_BIAS_BLOCK + (long)box.x * (j + (long)box.y * k);
      const float8 m = vload8(0, mask + v);
      if (!any(m != 0.0f)) continue;
      float8 z[VF_N], r[VF_K], g[VF_N], h[VF_N];
      VF_UNROLL for (int c = 0; c < VF_N; ++c) z[c] = vload8(0, x + c * (long)plane + v);
      VF_UNROLL for (int q = 0; q < VF_K; ++q) r[q] = vload8(0, post + q * (long)plane + v);
      vf_bias_voxel_terms(z, r, mean, precision, bias, VF_N, VF_K, g, h);
      VF_UNROLL for (int c = 0; c < VF_N; ++c) {
        G[c] += m * g[c];
        H[c] += m * h[c];
      }
    }
  VF_UNROLL for (int c = 0; c < VF_N; ++c) {
    const float4 g4 = G[c].lo + G[c].hi, h4 = H[c].lo + H[c].hi;
    out[(long)id * 2 * VF_N + c] = (g4.x + g4.y) + (g4.z + g4.w);
    out[(long)id * 2 * VF_N + VF_N + c] = (h4.x + h4.y) + (h4.z + h4.w);
  }
}

/* One work item per box row: z' = (z + o) exp(u(p)) - o for every channel over the row's
   span of mask vectors (voxels outside the mask stay finite: their z is 0), u by Horner's
   rule in x from the row's polynomial. */
__kernel void em_bias_apply(__global const float* restrict raw, /* VF_N planes, uncorrected */
                            __global float* restrict x,         /* VF_N planes, corrected */
                            __global const int2* restrict span, /* per row: [first, end) x */
                            const int rows, const int plane, const int guard,
                            __constant EmBias* bias) {
  const int row = get_global_id(0);
  if (row >= rows) return;
  const int2 xs = span[row];
  if (xs.x >= xs.y) return;
  const float y = (float)(row % bias->rows_y), z = (float)(row / bias->rows_y);
  float poly[VF_N][VF_BIAS_MAX_ORDER + 1];
  VF_UNROLL for (int c = 0; c < VF_N; ++c) vf_bias_row_polynomial(bias, y, z, c, poly[c]);
  const long base = guard + (long)row * bias->row;
  for (int i = xs.x; i < xs.y; ++i) {
    const float t = vf_bias_axis(bias, 0, (float)i);
    VF_UNROLL for (int c = 0; c < VF_N; ++c) {
      float u = poly[c][VF_BIAS_ORDER];
      VF_UNROLL for (int a = VF_BIAS_ORDER - 1; a >= 0; --a) u = u * t + poly[c][a];
      const float o = bias->offset[c];
      const long v = c * (long)plane + base + i;
      x[v] = (raw[v] + o) * exp(u) - o;
    }
  }
}
