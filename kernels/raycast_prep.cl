/* Per-voxel precomputation for the ray caster, redone when the materials or the gradient
   method change: the first paper's density volume (Eq. 4), the norm of several channels, and
   the gradient (3D Sobel, Eq. 5, or a forward / backward / central difference) of a scalar
   volume. */
#include "common/gradient.h"

/* D = sum_k alpha_k p_k over the active material slots, one work item per voxel. */
__kernel void raycast_density(__global const float* props, __constant RaycastParams* p,
                              __global float* density) {
  const long i = get_global_id(0);
  const long nvox = (long)p->dims[0] * p->dims[1] * p->dims[2];
  if (i < nvox) density[i] = vf_density_at(p, props, nvox, i);
}

/* |v| = sqrt(sum_k v_k^2) over the active slots, one work item per voxel. */
__kernel void raycast_norm(__global const float* props, __constant RaycastParams* p,
                           __global float* norm) {
  const long i = get_global_id(0);
  const long nvox = (long)p->dims[0] * p->dims[1] * p->dims[2];
  if (i < nvox) norm[i] = vf_norm_at(p, props, nvox, i);
}

/* (gx, gy, gz, |G|) in world units by method p->grad_method (VF_GRAD_*) at every voxel of
   the scalar volume at float offset `from` of vols, on the grid of p->dims and p->g2w, into
   the float4 volume at offset `to` of grad; one work item per voxel. */
__kernel void raycast_sobel(__global const float* vols, long from, __constant RaycastParams* p,
                            __global float4* grad, long to) {
  const int x = get_global_id(0), y = get_global_id(1), z = get_global_id(2);
  if (x >= p->dims[0] || y >= p->dims[1] || z >= p->dims[2]) return;
  float g[4];
  vf_gradient_at(p, vols + from, p->grad_method, x, y, z, g);
  grad[to + x + (long)p->dims[0] * (y + (long)p->dims[1] * z)] = (float4)(g[0], g[1], g[2], g[3]);
}

/* P&GF's decision input: the |G| of the n (2-4) channel gradient volumes of grad, interleaved
   into the float4 volume mags (0 past n), one work item per voxel. */
__kernel void raycast_magnitudes(__global const float4* grad, __global float4* mags, int n,
                                 long nvox) {
  const long i = get_global_id(0);
  if (i >= nvox) return;
  float m[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  for (int k = 0; k < n; ++k) m[k] = grad[k * nvox + i].w;
  mags[i] = (float4)(m[0], m[1], m[2], m[3]);
}

/* dst = src with NaN (the non-finite input voxels) as 0: the probability volumes of the
   material modes, where such a voxel holds no material. One work item per value. */
__kernel void raycast_nan_to_zero(__global const float* src, __global float* dst, long n) {
  const long i = get_global_id(0);
  if (i < n) dst[i] = isnan(src[i]) ? 0.0f : src[i];
}
