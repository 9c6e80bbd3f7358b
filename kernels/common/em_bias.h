/* The bias field inside EM (Wells et al. 1996; Van Leemput et al. 1999; here in the linear
   form of Ashburner and Friston's unified segmentation), shared by kernels/em_bias.cl and the
   host. Channel c of voxel i is corrected by a smooth multiplicative field,
     t_ic = exp(u_c(p_i)) x_ic,   u_c(p) = sum_j beta_cj phi_j(p),
   and the mixture models t. phi_j are the monomials of degree 1 to the order in the voxel's
   box position scaled to [-1, 1], each minus its mean over the mask: no constant term (the
   class means carry it) and sum_i u_c(p_i) = 0, so the field's Jacobian adds nothing to the
   log-likelihood and fits with and without a field compare directly.
   The device holds z_ic = (x_ic - m_c) / s_c (em_data's normalisation); the corrected
   z'_ic = (z_ic + o_c) exp(u_c) - o_c with o_c = m_c / s_c.
   A Gauss-Newton step on beta needs, per voxel and channel, the gradient and curvature of the
   negative log-likelihood in u at the current field (a_ic = z'_ic + o_c, the corrected value
   in units of s_c; Lambda_k the class precision):
     g_ic = a_ic sum_k r_ik [Lambda_k (z'_i - mu_k)]_c,  h_ic = a_ic^2 sum_k r_ik Lambda_k,cc
   (the Jacobian's -1 per voxel sums to 0 against the centred monomials). */
#ifndef VOXFUSE_EM_BIAS_H
#define VOXFUSE_EM_BIAS_H

#include "em_shared.h"

#define VF_BIAS_MAX_ORDER 4
#define VF_BIAS_MAX_TERMS 34 /* monomials of degree 1..4 in three variables: 3 + 6 + 10 + 15 */
/* Edge of the cubic blocks of box voxels whose g and h em_bias_terms sums. */
#define VF_BIAS_BLOCK 8

/* The order and its term count: compile-time in the kernels (VF_BIAS_ORDER, so the loops
   unroll), from the parameters on the host. */
#ifdef VF_BIAS_ORDER
#define vf_bias_order(b) VF_BIAS_ORDER
#define vf_bias_terms(b) \
  (VF_BIAS_ORDER * (VF_BIAS_ORDER * VF_BIAS_ORDER + 6 * VF_BIAS_ORDER + 11) / 6)
#else
#define vf_bias_order(b) ((b)->order)
#define vf_bias_terms(b) ((b)->terms)
#endif

/* The field on the device: coefficients per channel and term, the monomials' mask means,
   the box-to-[-1, 1] map and the channels' offsets o_c. */
typedef struct {
  float coef[VF_EM_MAX_CHANNELS * VF_BIAS_MAX_TERMS];
  float term_mean[VF_BIAS_MAX_TERMS];
  float offset[VF_EM_MAX_CHANNELS]; /* o_c = m_c / s_c */
  float origin[4];                  /* box position of -1 on each axis */
  float inv_half[4];                /* 1 / half the box's extent per axis */
  vf_int terms, order, row, rows_y; /* row: box row length; rows_y: rows per slice */
} EmBias;

/* Box position to [-1, 1] on axis a. */
VF_FN float vf_bias_axis(const VF_CONSTANT EmBias* b, vf_int a, float p) {
  return (p - b->origin[a]) * b->inv_half[a] - 1.0f;
}

/* Powers 0..order of t. */
VF_FN void vf_bias_powers(const VF_CONSTANT EmBias* b, float t, float* p) {
  p[0] = 1.0f;
  VF_UNROLL for (vf_int e = 1; e <= vf_bias_order(b); ++e) p[e] = p[e - 1] * t;
}

/* The centred monomials at box position (x, y, z), in the order degree 1..order, then
   decreasing power of x, then of y. Returns the number of terms. */
VF_FN vf_int vf_bias_monomials(const VF_CONSTANT EmBias* b, float x, float y, float z, float* phi) {
  float pu[VF_BIAS_MAX_ORDER + 1], pv[VF_BIAS_MAX_ORDER + 1], pw[VF_BIAS_MAX_ORDER + 1];
  vf_bias_powers(b, vf_bias_axis(b, 0, x), pu);
  vf_bias_powers(b, vf_bias_axis(b, 1, y), pv);
  vf_bias_powers(b, vf_bias_axis(b, 2, z), pw);
  vf_int t = 0;
  VF_UNROLL for (vf_int d = 1; d <= vf_bias_order(b); ++d) {
    VF_UNROLL for (vf_int a = d; a >= 0; --a) {
      VF_UNROLL for (vf_int c = d - a; c >= 0; --c, ++t) {
        phi[t] = pu[a] * pv[c] * pw[d - a - c] - b->term_mean[t];
      }
    }
  }
  return t;
}

/* u_c along one box row (y, z) as a polynomial in the row's scaled x: poly[a] multiplies x^a
   (the kernel's row-wise form of the sum over monomials below). */
VF_FN void vf_bias_row_polynomial(const VF_CONSTANT EmBias* b, float y, float z, vf_int c,
                                  float* poly) {
  float pv[VF_BIAS_MAX_ORDER + 1], pw[VF_BIAS_MAX_ORDER + 1];
  vf_bias_powers(b, vf_bias_axis(b, 1, y), pv);
  vf_bias_powers(b, vf_bias_axis(b, 2, z), pw);
  VF_UNROLL for (vf_int a = 0; a <= vf_bias_order(b); ++a) poly[a] = 0.0f;
  vf_int t = 0;
  VF_UNROLL for (vf_int d = 1; d <= vf_bias_order(b); ++d) {
    VF_UNROLL for (vf_int a = d; a >= 0; --a) {
      VF_UNROLL for (vf_int e = d - a; e >= 0; --e, ++t) {
        const float k = b->coef[c * VF_BIAS_MAX_TERMS + t];
        poly[a] += k * pv[e] * pw[d - a - e];
        poly[0] -= k * b->term_mean[t];
      }
    }
  }
}

/* u_c at a voxel from its centred monomials. */
VF_FN float vf_bias_log_field(const VF_CONSTANT EmBias* b, const float* phi, vf_int c) {
  float u = 0.0f;
  VF_UNROLL for (vf_int t = 0; t < vf_bias_terms(b); ++t) u +=
      b->coef[c * VF_BIAS_MAX_TERMS + t] * phi[t];
  return u;
}

/* g_c and h_c of one voxel (above) from its corrected channels z, posteriors r and the
   classes' means and precisions (precision: K blocks of n x n, row-major). Over vf_real: one
   voxel on the host, a vector of voxels of a row in em_bias_terms. */
VF_FN void vf_bias_voxel_terms(const vf_real* z, const vf_real* r, const VF_CONSTANT float* mean,
                               const VF_CONSTANT float* precision, const VF_CONSTANT EmBias* b,
                               vf_int n, vf_int K, vf_real* g, vf_real* h) {
  VF_UNROLL for (vf_int c = 0; c < n; ++c) g[c] = h[c] = 0.0f;
  VF_UNROLL for (vf_int k = 0; k < K; ++k) {
    const VF_CONSTANT float* L = precision + k * n * n;
    VF_UNROLL for (vf_int c = 0; c < n; ++c) {
      vf_real q = 0.0f;
      VF_UNROLL for (vf_int e = 0; e < n; ++e) q += L[c * n + e] * (z[e] - mean[k * n + e]);
      g[c] += r[k] * q;
      h[c] += r[k] * L[c * n + c];
    }
  }
  VF_UNROLL for (vf_int c = 0; c < n; ++c) {
    const vf_real a = z[c] + b->offset[c];
    g[c] *= a;
    h[c] *= a * a;
  }
}

#endif
