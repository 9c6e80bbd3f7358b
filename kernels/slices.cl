/* Colours axis-aligned slices of K property volumes (channels or tissue probabilities) with
   the first paper's Eq. 2, C = sum_k C_k p_k: one work item per output pixel. */
#include "common/slices_shared.h"
#include "common/trilinear.h"

__kernel void slices_colour(__global const float* props, /* K planar volumes, x fastest */
                            __constant SliceParams* params, __global float4* out) {
  const int px = get_global_id(0), py = get_global_id(1);
  SliceParams p = *params;
  if (px >= p.width || py >= p.height) return;
  float xyz[3];
  vf_slice_voxel(&p, px, py, xyz);
  const long n = (long)p.dims[0] * p.dims[1] * p.dims[2];
  float3 c = (float3)(0.0f);
  for (int k = 0; k < p.props; ++k) {
    /* A property with no colour adds nothing: do not even sample it. */
    if (p.colour[k][0] == 0.0f && p.colour[k][1] == 0.0f && p.colour[k][2] == 0.0f) continue;
    const float v =
        vf_trilinear(props + k * n, p.dims[0], p.dims[1], p.dims[2], xyz[0], xyz[1], xyz[2]);
    const float w = vf_slice_weight(&p, k, v);
    c += w * (float3)(p.colour[k][0], p.colour[k][1], p.colour[k][2]);
  }
  out[py * p.width + px] = (float4)(clamp(c, 0.0f, 1.0f), 1.0f);
}
