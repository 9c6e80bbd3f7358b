/* Final outputs of the mixture: the label of each masked voxel (1 + argmax_k r_ik; the
   lower class wins ties) and, for u8/u16 storage, posteriors quantised so that each voxel's
   K values still add up to the full scale exactly (largest-remainder rounding).
   Compile-time: VF_K. */
#include "common/em_shared.h"

__kernel void em_labels(__global const int* voxel, __global const float* post, const int voxels,
                        const int plane, const int guard, /* layout of the K posterior planes */
                        const float scale,                /* 255, 65535, or 0: no quantisation */
                        __global uchar* labels,           /* one per masked voxel */
                        __global ushort* quantised) {     /* VF_K per masked voxel, if scale > 0 */
  const int i = get_global_id(0);
  if (i >= voxels) return;
  const long v = guard + voxel[i];
  float r[VF_K];
  int best = 0;
  VF_UNROLL for (int k = 0; k < VF_K; ++k) {
    r[k] = post[k * (long)plane + v];
    if (r[k] > r[best]) best = k;
  }
  labels[i] = (uchar)(best + 1);
  if (scale <= 0.0f) return;
  /* Floor every share, then hand the missing units to the largest remainders. */
  int q[VF_K], total = 0;
  float rem[VF_K];
  VF_UNROLL for (int k = 0; k < VF_K; ++k) {
    const float s = clamp(r[k], 0.0f, 1.0f) * scale;
    q[k] = (int)floor(s);
    rem[k] = s - (float)q[k];
    total += q[k];
  }
  for (int missing = (int)scale - total; missing > 0; --missing) {
    int m = 0;
    VF_UNROLL for (int k = 1; k < VF_K; ++k) if (rem[k] > rem[m]) m = k;
    q[m] += 1;
    rem[m] = -1.0f;
  }
  VF_UNROLL for (int k = 0; k < VF_K; ++k) quantised[(long)i * VF_K + k] = (ushort)q[k];
}
