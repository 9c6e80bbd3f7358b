/* One EM iteration's device work: the E-step of the neighbourhood-weighted Gaussian mixture
   (the first paper's Eq. 1), log r_ik = log beta_k + log N(x_i | mu_k, Sigma_k) + [neighbourhood
   term], normalised with log-sum-exp, fused with the reduction of the M-step statistics of the
   new posteriors (sum r, sum r x, sum r x x^T) and of the log-likelihood.
   One work item walks one row of the box in vectors of VF_W voxels (explicit vectors: PoCL
   does not vectorise across work items here), skipping vectors with no voxel in the mask;
   its sums go to local memory, one barrier, and each work item then adds up columns of its
   group. Compile-time: VF_N channels, VF_K classes, VF_DIAG, VF_WEIGHTING, VF_NB neighbours,
   VF_W vector width (8 or 16), VF_GROUP work-group size. */
#define VF_CAT_(a, b) a##b
#define VF_CAT(a, b) VF_CAT_(a, b)
#define vf_real VF_CAT(float, VF_W)
#define vf_load(p) VF_CAT(vload, VF_W)(0, p)
#define vf_store(v, p) VF_CAT(vstore, VF_W)(v, 0, p)
#include "common/em_shared.h"

#if VF_DIAG
#define VF_SECOND VF_N
#else
#define VF_SECOND (VF_N * (VF_N + 1) / 2)
#endif
#define VF_STATS (1 + VF_N + VF_SECOND)  /* per class */
#define VF_COLUMNS (VF_K * VF_STATS + 1) /* all classes, then the log-likelihood */

/* Sum of the lanes of a vector. */
inline float vf_hsum(vf_real v) {
#if VF_W == 16
  const float8 a = v.lo + v.hi;
#else
  const float8 a = v;
#endif
  const float4 b = a.lo + a.hi;
  const float2 c = b.lo + b.hi;
  return c.x + c.y;
}

__kernel __attribute__((reqd_work_group_size(VF_GROUP, 1, 1)))
void em_estep(__global const float* restrict x,    /* VF_N planes: normalised channels */
              __global const float* restrict mask, /* 1 plane: 1 inside, 0 outside */
              __global const float* restrict prev, /* VF_K planes: last posteriors */
              __global float* restrict post,       /* VF_K planes: new posteriors */
              __constant EmClass* cls, __constant EmParams* p,
              __global float* restrict partial) {  /* VF_COLUMNS per work group */
  __local float terms[VF_GROUP * VF_COLUMNS];
  const int row = get_global_id(0), l = get_local_id(0);
  const long plane = p->plane;
  vf_real acc[VF_COLUMNS];
  VF_UNROLL for (int j = 0; j < VF_COLUMNS; ++j) acc[j] = 0.0f;
  if (row < p->rows) {
    for (int x0 = 0; x0 < p->row; x0 += VF_W) {
      const long b = p->guard + (long)row * p->row + x0;
      const vf_real m = vf_load(mask + b);
      if (!any(m != 0.0f)) continue;
      vf_real xi[VF_N], lr[VF_K];
      VF_UNROLL for (int c = 0; c < VF_N; ++c) xi[c] = vf_load(x + c * plane + b);
      vf_em_log_joint(xi, cls, VF_N, VF_K, VF_DIAG, VF_WEIGHTING != VF_WEIGHT_PRIOR, lr);
#if VF_WEIGHTING != VF_WEIGHT_NONE
      vf_real w[VF_K];
      VF_UNROLL for (int k = 0; k < VF_K; ++k) {
        w[k] = 0.0f;
        VF_UNROLL for (int j = 0; j < VF_NB; ++j) w[k] += p->weight[j] * vf_load(prev + k * plane + b + p->offset[j]);
      }
      vf_em_neighbour_mean(w, VF_K);
      vf_em_apply_weighting(VF_WEIGHTING, p->strength, w, cls, VF_K, lr);
#endif
      acc[VF_COLUMNS - 1] += m * vf_em_normalise(lr, VF_K);
      VF_UNROLL for (int k = 0; k < VF_K; ++k) {
        const vf_real r = lr[k] * m; /* 0 outside the mask, so W stays an in-mask mean */
        vf_store(r, post + k * plane + b);
        vf_real* a = acc + k * VF_STATS;
        a[0] += r;
        VF_UNROLL for (int c = 0; c < VF_N; ++c) a[1 + c] += r * xi[c];
        int s = 1 + VF_N;
        VF_UNROLL for (int i = 0; i < VF_N; ++i) {
#if VF_DIAG
          a[s++] += r * xi[i] * xi[i];
#else
          VF_UNROLL for (int c = 0; c <= i; ++c) a[s++] += r * xi[i] * xi[c];
#endif
        }
      }
    }
  }
  VF_UNROLL for (int j = 0; j < VF_COLUMNS; ++j) terms[l * VF_COLUMNS + j] = vf_hsum(acc[j]);
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int j = l; j < VF_COLUMNS; j += VF_GROUP) {
    float sum = 0.0f;
    for (int g = 0; g < VF_GROUP; ++g) sum += terms[g * VF_COLUMNS + j];
    partial[(long)get_group_id(0) * VF_COLUMNS + j] = sum;
  }
}
