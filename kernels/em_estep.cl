/* One EM iteration's device work: the E-step of the neighbourhood-weighted Gaussian mixture
   (the first paper's Eq. 1), log r_ik = log beta_k + log N(x_i | mu_k, Sigma_k) + [neighbourhood
   term], normalised with log-sum-exp, fused with the reduction of the M-step statistics of the
   new posteriors (sum r, sum r x, sum r x x^T) and of the log-likelihood.
   One work item walks one row of the box in vectors of VF_W voxels (explicit vectors: PoCL
   does not vectorise across work items here), over the row's span of vectors that hold mask
   voxels (from the host), skipping vectors inside the span with no voxel in the mask; its
   sums go to local memory, one barrier, and each work item then adds up columns of its group.
   The weighted E-step's window reads the neighbour rows one vector before and after the
   span: in bounds, as rows with mask voxels lie at least one row inside the box and each
   plane has a guard of VF_EM_ROW_ALIGN floats at either end.
   Compile-time: VF_N channels, VF_K classes, VF_DIAG, VF_WEIGHTING, VF_ROWS_C / VF_ROWS_S
   (bit r set: stencil row r has a centre / side neighbour, see EmParams), VF_W vector width
   (8 or 16), VF_GROUP work-group size, VF_OUTLIER (0: none; L + 1: the last class is the
   outlier class of common/em_outlier.h on channel L), VF_WEIGHT_ONLY (bit k set: class k is
   a mixel class, whose moments the M-step does not use: only its sum r is reduced, so its
   accumulators fold away at compile time; its other columns come back 0). */
#define VF_CAT_(a, b) a##b
#define VF_CAT(a, b) VF_CAT_(a, b)
#define vf_real VF_CAT(float, VF_W)
#define vf_load(p) VF_CAT(vload, VF_W)(0, p)
#define vf_store(v, p) VF_CAT(vstore, VF_W)(v, 0, p)
#include "common/em_outlier.h"
#include "common/em_shared.h"

#ifndef VF_OUTLIER
#define VF_OUTLIER 0
#endif
#ifndef VF_WEIGHT_ONLY
#define VF_WEIGHT_ONLY 0
#endif
#define VF_TISSUES (VF_K - (VF_OUTLIER ? 1 : 0))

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

#if VF_WEIGHTING != VF_WEIGHT_NONE
/* Lane i of the result is voxel x0 + i - 1 (its x - 1 neighbour) from the aligned vectors at
   x0 - VF_W (a) and x0 (b); written as a vector literal of swizzles, which compiles to one
   two-source permute, where a shifted load would straddle two cache lines. */
VF_FN vf_real vf_left(vf_real a, vf_real b) {
#if VF_W == 16
  return (float16)(a.sf, b.s012, b.s3456, b.s789abcde);
#else
  return (float8)(a.s7, b.s012, b.s3456);
#endif
}

/* Lane i of the result is voxel x0 + i + 1 (its x + 1 neighbour) from the aligned vectors at
   x0 (a) and x0 + VF_W (b). */
VF_FN vf_real vf_right(vf_real a, vf_real b) {
#if VF_W == 16
  return (float16)(a.s1234, a.s56789abc, a.sdef, b.s0);
#else
  return (float8)(a.s1234, a.s567, b.s0);
#endif
}

/* The neighbour rows' previous posteriors of every class at the aligned vector b, summed with
   their weights before any shift (shifting is linear): `side` for the dx = -1 / +1 voxels,
   `centre` for the dx = 0 voxels. Rows not in the stencil are dropped at compile time. */
VF_FN void vf_stencil_sums(__global const float* restrict prev, long plane, long b,
                           __constant EmParams* p, vf_real* side, vf_real* centre) {
  VF_UNROLL for (int k = 0; k < VF_K; ++k) {
    side[k] = 0.0f;
    centre[k] = 0.0f;
    VF_UNROLL for (int r = 0; r < VF_EM_STENCIL_ROWS; ++r) {
      if (!((VF_ROWS_C | VF_ROWS_S) & (1 << r))) continue;
      const vf_real v = vf_load(prev + k * plane + b + p->row_offset[r]);
      if (VF_ROWS_S & (1 << r)) side[k] += p->side[r] * v;
      if (VF_ROWS_C & (1 << r)) centre[k] += p->centre[r] * v;
    }
  }
}
#endif

__kernel __attribute__((reqd_work_group_size(VF_GROUP, 1, 1))) void em_estep(
    __global const float* restrict x,    /* VF_N planes: normalised channels */
    __global const float* restrict mask, /* 1 plane: 1 inside, 0 outside */
    __global const int2* restrict span,  /* per row: [first, end) x of its mask vectors */
    __global const float* restrict prev, /* VF_K planes: last posteriors */
    __global float* restrict post,       /* VF_K planes: new posteriors */
    __constant EmClass* cls, __constant EmParams* p,
    __global float* restrict partial) { /* VF_COLUMNS per work group */
  __local float terms[VF_GROUP * VF_COLUMNS];
  const int row = get_global_id(0), l = get_local_id(0);
  const long plane = p->plane;
  vf_real acc[VF_COLUMNS];
  VF_UNROLL for (int j = 0; j < VF_COLUMNS; ++j) acc[j] = 0.0f;
  const int2 xs = row < p->rows ? span[row] : (int2)(0, 0);
  const long base = p->guard + (long)row * p->row;
#if VF_WEIGHTING != VF_WEIGHT_NONE
  /* Sliding window along the row, so each step loads one new aligned vector per neighbour
     row and class (9 instead of 27 shifted loads, which straddle cache lines) and shifts in
     registers: for the current vector, sc holds its side sums and part its W terms from the
     x - 1 and x neighbours; the step's new sums (sn, cn, one vector ahead) complete its
     x + 1 terms and start the next vector's part. Before the first vector, sn / cn hold the
     sums one vector before the span (only its last lane is used, for the x - 1 terms). */
  vf_real sc[VF_K], part[VF_K], sn[VF_K], cn[VF_K];
  if (xs.x < xs.y) {
    vf_stencil_sums(prev, plane, base + xs.x - VF_W, p, sn, cn);
    vf_stencil_sums(prev, plane, base + xs.x, p, sc, part);
    VF_UNROLL for (int k = 0; k < VF_K; ++k) part[k] += vf_left(sn[k], sc[k]);
  }
#endif
  for (int x0 = xs.x; x0 < xs.y; x0 += VF_W) {
    const long b = base + x0;
#if VF_WEIGHTING != VF_WEIGHT_NONE
    vf_stencil_sums(prev, plane, b + VF_W, p, sn, cn);
#endif
    const vf_real m = vf_load(mask + b);
    if (any(m != 0.0f)) {
      vf_real xi[VF_N], lr[VF_K];
      VF_UNROLL for (int c = 0; c < VF_N; ++c) xi[c] = vf_load(x + c * plane + b);
      vf_em_log_joint(xi, cls, VF_N, VF_TISSUES, VF_DIAG, VF_WEIGHTING != VF_WEIGHT_PRIOR, lr);
#if VF_OUTLIER
      lr[VF_K - 1] =
          vf_em_outlier_log(xi, cls + VF_K - 1, VF_OUTLIER - 1, VF_WEIGHTING != VF_WEIGHT_PRIOR);
#endif
#if VF_WEIGHTING != VF_WEIGHT_NONE
      /* W_ik from the window: the x + 1 neighbours by a permute of the side sums. */
      vf_real w[VF_K];
      VF_UNROLL for (int k = 0; k < VF_K; ++k) w[k] = part[k] + vf_right(sc[k], sn[k]);
      vf_em_neighbour_mean(w, VF_K);
#if VF_WEIGHTING == VF_WEIGHT_PRIOR
      vf_em_mixing_prior(p->strength, cls, VF_K, w); /* a factor of N: no log per class */
      acc[VF_COLUMNS - 1] += m * vf_em_normalise(lr, w, VF_K);
#else
      vf_em_apply_weighting(VF_WEIGHTING, p->strength, w, cls, VF_K, lr);
      acc[VF_COLUMNS - 1] += m * vf_em_normalise(lr, 0, VF_K);
#endif
#else
      acc[VF_COLUMNS - 1] += m * vf_em_normalise(lr, 0, VF_K);
#endif
      VF_UNROLL for (int k = 0; k < VF_K; ++k) {
        const vf_real r = lr[k] * m; /* 0 outside the mask, so W stays an in-mask mean */
        vf_store(r, post + k * plane + b);
        vf_real* a = acc + k * VF_STATS;
        a[0] += r;
        if (VF_WEIGHT_ONLY & (1 << k)) continue;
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
#if VF_WEIGHTING != VF_WEIGHT_NONE
    VF_UNROLL for (int k = 0; k < VF_K; ++k) {
      part[k] = vf_left(sc[k], sn[k]) + cn[k];
      sc[k] = sn[k];
    }
#endif
  }
  VF_UNROLL for (int j = 0; j < VF_COLUMNS; ++j) terms[l * VF_COLUMNS + j] = vf_hsum(acc[j]);
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int j = l; j < VF_COLUMNS; j += VF_GROUP) {
    float sum = 0.0f;
    for (int g = 0; g < VF_GROUP; ++g) sum += terms[g * VF_COLUMNS + j];
    partial[(long)get_group_id(0) * VF_COLUMNS + j] = sum;
  }
}
