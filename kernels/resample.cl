/* A volume sampled at the voxels of a reference grid (common/resample_shared.h): one work
   item per reference voxel, writing its value and its validity (1 inside the source). */
#include "common/resample_shared.h"

__kernel void resample(__global const float* src, __constant ResampleParams* params,
                       __global float* out, __global uchar* valid) {
  const int i = get_global_id(0), j = get_global_id(1), k = get_global_id(2);
  ResampleParams p = *params;
  if (i >= p.ref_dims[0] || j >= p.ref_dims[1] || k >= p.ref_dims[2]) return;
  int inside = 0;
  const float v = vf_resample_voxel(&p, src, i, j, k, &inside);
  const long o = (long)i + (long)p.ref_dims[0] * ((long)j + (long)p.ref_dims[1] * (long)k);
  out[o] = v;
  valid[o] = (uchar)inside;
}
