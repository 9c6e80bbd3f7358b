/* The neighbourhood-weighted Gaussian mixture's per-voxel terms and parameter layout, shared
   by the EM kernels and the host. Notation follows the README: x_i the voxel's channel
   vector, mu_k / Sigma_k = L_k L_k^T a class's mean and covariance, beta_k its weight, W_ik the
   neighbourhood weight (mean of the neighbours' previous posteriors), s the strength.
   The terms are written over vf_real: float on the host, a vector of VF_W floats in the
   kernels (one work item handles VF_W neighbouring voxels of a row at once). */
#ifndef VOXFUSE_EM_SHARED_H
#define VOXFUSE_EM_SHARED_H

#include "portable.h"

#define VF_EM_MAX_CHANNELS 8
#define VF_EM_MAX_CLASSES 16
#define VF_EM_TRI (VF_EM_MAX_CHANNELS * (VF_EM_MAX_CHANNELS + 1) / 2)
/* Rows of the device box are padded to a multiple of this (the widest vector used). */
#define VF_EM_ROW_ALIGN 16

/* How W_ik enters log r_ik (the README's table). */
#define VF_WEIGHT_NONE 0  /* plain mixture */
#define VF_WEIGHT_PAPER 1 /* Eq. 1 with an exponent: + s log W_ik */
#define VF_WEIGHT_PRIOR 2 /* mixing prior: beta_k replaced by (1 - s) beta_k + s W_ik */
#define VF_WEIGHT_POTTS 3 /* mean-field Potts: + s W_ik */

#ifndef vf_real
#define vf_real float
#endif
/* max and min that also take vectors (portable.h's vf_max is scalar). */
#ifdef __OPENCL_VERSION__
#define vf_em_max fmax
#define vf_em_min fmin
#else
#define vf_em_max std::fmax
#define vf_em_min std::fmin
#endif

/* One class on the device: mean, packed lower-triangular L^-1 (row r holds r + 1 entries),
   log of the Gaussian's normalising constant, log beta_k and beta_k. */
typedef struct {
  float mean[VF_EM_MAX_CHANNELS];
  float chol_inv[VF_EM_TRI];
  float log_norm; /* -n/2 log 2 pi - sum log L_rr */
  float log_beta;
  float beta;
  float pad;
} EmClass;

/* The device box: planes of `plane` floats (one per channel, class or the mask); voxel
   (x, y, z) of the box sits at guard + x + row * (y + rows_y * z) in its plane.
   The neighbourhood is given per neighbour row: the 3 x 3 rows (dy, dz) around a voxel's row,
   index r = (dy + 1) + 3 (dz + 1), each with the weight of its voxel at dx = 0 and the weight
   shared by dx = -1 and dx = +1 (the stencil is symmetric in x); 0 where not a neighbour. */
#define VF_EM_STENCIL_ROWS 9
typedef struct {
  vf_int row;        /* box row length (padded to VF_EM_ROW_ALIGN) */
  vf_int rows;       /* rows_y * rows_z */
  vf_int guard;      /* floats before the first voxel of a plane */
  vf_int plane;      /* floats per plane */
  vf_int neighbours; /* neighbours in the stencil (for reports; the kernels use the rows) */
  float strength;    /* s */
  float pad[2];
  vf_int row_offset[VF_EM_STENCIL_ROWS]; /* box-index offset of each neighbour row */
  float centre[VF_EM_STENCIL_ROWS];      /* weight of (0, dy, dz) */
  float side[VF_EM_STENCIL_ROWS];        /* weight of (-1, dy, dz) and of (+1, dy, dz) */
  float pad2;
} EmParams;

/* log beta_k + log N(x | mu_k, Sigma_k) for every class (diag != 0: L^-1 is diagonal). */
VF_FN void vf_em_log_joint(const vf_real* x, const VF_CONSTANT EmClass* cls, vf_int n, vf_int K,
                           vf_int diag, vf_int with_beta, vf_real* out) {
  VF_UNROLL for (vf_int k = 0; k < K; ++k) {
    vf_real q = 0.0f;
    vf_int t = 0;
    VF_UNROLL for (vf_int r = 0; r < n; ++r) {
      vf_real y = 0.0f;
      if (diag) {
        t += r;
        y = cls[k].chol_inv[t] * (x[r] - cls[k].mean[r]);
        t += 1;
      } else {
        VF_UNROLL for (vf_int c = 0; c <= r; ++c, ++t) y +=
            cls[k].chol_inv[t] * (x[c] - cls[k].mean[c]);
      }
      q += y * y;
    }
    out[k] = cls[k].log_norm - 0.5f * q + (with_beta ? cls[k].log_beta : 0.0f);
  }
}

/* W_ik from the weighted sums of the neighbours' previous posteriors: posteriors are 0
   outside the mask and sum to 1 inside, so the in-mask weight is the sum over classes.
   No in-mask neighbour: W = 1/K (no information), through a tiny epsilon rather than a
   branch so the same code serves vectors. */
VF_FN void vf_em_neighbour_mean(vf_real* w, vf_int K) {
  const float eps = 1e-20f;
  vf_real total = eps;
  VF_UNROLL for (vf_int k = 0; k < K; ++k) total += w[k];
  const vf_real inv = 1.0f / total;
  VF_UNROLL for (vf_int k = 0; k < K; ++k) w[k] = (w[k] + eps / (float)K) * inv;
}

/* Adds the neighbourhood term to log r (which holds log N plus log beta); PRIOR goes through
   vf_em_mixing_prior and vf_em_normalise's factor instead (or here, at the cost of a log). */
VF_FN void vf_em_apply_weighting(vf_int mode, float s, const vf_real* w,
                                 const VF_CONSTANT EmClass* cls, vf_int K, vf_real* lr) {
  VF_UNROLL for (vf_int k = 0; k < K; ++k) {
    if (mode == VF_WEIGHT_PAPER) lr[k] += s * vf_log(vf_em_max(w[k], 1e-6f));
    if (mode == VF_WEIGHT_PRIOR)
      lr[k] += vf_log(vf_em_max((1.0f - s) * cls[k].beta + s * w[k], 1e-30f));
    if (mode == VF_WEIGHT_POTTS) lr[k] += s * w[k];
  }
}

/* The mixing prior of PRIOR, (1 - s) beta_k + s W_ik, floored at 1e-30 like its log was. */
VF_FN void vf_em_mixing_prior(float s, const VF_CONSTANT EmClass* cls, vf_int K, vf_real* w) {
  VF_UNROLL for (vf_int k = 0; k < K; ++k) w[k] =
      vf_em_max((1.0f - s) * cls[k].beta + s * w[k], 1e-30f);
}

/* Log-sum-exp normalisation in place: lr becomes the posteriors; returns log sum_k exp(lr).
   With a factor (PRIOR's mixing prior; lr then holds log N only), exp(lr_k) is multiplied
   by factor_k: r = N pi / sum N pi without a log per class (a log per class and voxel cost
   a third of the weighted E-step), and the sum stays at least the factor of the largest lr,
   so it cannot underflow.
   exp is clamped at exp(-80) relative to the largest class, so the posteriors never become
   denormal floats: every operation on one costs a microcode assist on x86 CPUs, and the
   posteriors of far classes made the kernels 2-3x slower (the next E-step reads them
   again). A posterior changes by at most exp(-80) / factor, below 1e-12 (W_ik >= 1e-20 /
   (K * total weight) in vf_em_neighbour_mean). */
VF_FN vf_real vf_em_normalise(vf_real* lr, const vf_real* factor, vf_int K) {
  vf_real m = lr[0];
  VF_UNROLL for (vf_int k = 1; k < K; ++k) m = vf_em_max(m, lr[k]);
  vf_real sum = 0.0f;
  VF_UNROLL for (vf_int k = 0; k < K; ++k) {
    lr[k] = vf_exp(vf_em_max(lr[k] - m, -80.0f));
    if (factor) lr[k] *= factor[k];
    sum += lr[k];
  }
  const vf_real inv = 1.0f / sum;
  VF_UNROLL for (vf_int k = 0; k < K; ++k) lr[k] *= inv;
  return m + vf_log(sum);
}

#endif
