/* The decision functions' shared pieces (docs/fusion.md "Decision functions"), used by
   kernels/raycast.cl and the scalar C++ reference alike:
   - the helpers that code emitted from a decision expression calls (host/render/
     decision_expr.cpp writes `VF_EXPR_OPP(P, G, A)` / `VF_EXPR_MPP(P, G, A, W)` over them,
     and the reference interprets the same tree with the same helpers, so both sides do the
     same float operations);
   - turning an OPP value into an index and MPP weights into normalised weights, NaN-safe;
   - the range table (the second paper's Eqs. 6-7): the first rule whose intervals all hold
     their inputs, else the default. */
#ifndef VOXFUSE_DECISION_H
#define VOXFUSE_DECISION_H

#include "raycast_shared.h"

/* --- expression helpers: every value is a float, truth is "non-zero and not NaN" --- */
VF_FN vf_int vf_x_t(float x) {
  return x < 0.0f || x > 0.0f;
}
VF_FN float vf_x_b(vf_int c) {
  return c ? 1.0f : 0.0f;
}
VF_FN float vf_x_lt(float a, float b) {
  return vf_x_b(a < b);
}
VF_FN float vf_x_le(float a, float b) {
  return vf_x_b(a <= b);
}
VF_FN float vf_x_gt(float a, float b) {
  return vf_x_b(a > b);
}
VF_FN float vf_x_ge(float a, float b) {
  return vf_x_b(a >= b);
}
VF_FN float vf_x_eq(float a, float b) {
  return vf_x_b(a == b);
}
VF_FN float vf_x_ne(float a, float b) {
  return vf_x_b(!(a == b));
}
VF_FN float vf_x_and(float a, float b) {
  return vf_x_b(vf_x_t(a) && vf_x_t(b));
}
VF_FN float vf_x_or(float a, float b) {
  return vf_x_b(vf_x_t(a) || vf_x_t(b));
}
VF_FN float vf_x_not(float a) {
  return vf_x_b(!vf_x_t(a));
}
/* c ? a : b with both sides evaluated (they are pure); a NaN condition takes b. */
VF_FN float vf_x_sel(float c, float a, float b) {
  return vf_x_t(c) ? a : b;
}
VF_FN float vf_x_abs(float a) {
  return a < 0.0f ? -a : a;
}
VF_FN float vf_x_clamp(float x, float lo, float hi) {
  return vf_min(vf_max(x, lo), hi);
}
/* Material index m_i of a label object: its value rounded to the nearest integer. */
VF_FN float vf_x_label(float v) {
  return vf_floor(v + 0.5f);
}

/* OPP: the expression's value is a 1-based index, rounded to the nearest integer and
   clamped to 1..n; returned 0-based. NaN (and anything below 1.5) gives the first input. */
VF_FN vf_int vf_x_index(float v, vf_int n) {
  if (!(v >= 1.5f)) return 0;
  if (!(v < (float)n - 0.5f)) return n - 1;
  return (vf_int)vf_floor(v + 0.5f) - 1;
}

/* MPP: negative and NaN weights count as 0, the rest are normalised to sum 1; when none is
   positive (or their sum overflows) the decision falls back to max-property on x, the
   method's own input (one-hot of the argmax). */
VF_FN void vf_x_weights(const float* x, vf_int n, float* w) {
  float sum = 0.0f;
  for (vf_int i = 0; i < n; ++i) {
    w[i] = w[i] > 0.0f ? w[i] : 0.0f;
    sum += w[i];
  }
  if (!(sum > 0.0f && sum <= 3.4e38f)) {
    vf_int j = 0;
    for (vf_int i = 1; i < n; ++i) j = x[i] > x[j] ? i : j;
    for (vf_int i = 0; i < n; ++i) w[i] = i == j ? 1.0f : 0.0f;
    return;
  }
  const float inv = 1.0f / sum;
  for (vf_int i = 0; i < n; ++i) w[i] *= inv;
}

/* --- range table --- */
/* Input `code` (kind * VF_RC_MAX_PROPS + slot; kinds VF_IN_*) of one sample. */
#define VF_IN_P 0   /* property v_i */
#define VF_IN_G 1   /* gradient magnitude |g_i| */
#define VF_IN_M 2   /* material index (label) */
#define VF_IN_A 3   /* opacity of the material (MF, SF) or of the shaded colour (CF) */
#define VF_IN_RED 4 /* its red, green and blue: C holds 4 floats (rgba) per input */
#define VF_IN_GREEN 5
#define VF_IN_BLUE 6
VF_FN float vf_decision_input(const float* P, const float* G, const float* A, const float* C,
                              vf_int code) {
  const vf_int kind = code / VF_RC_MAX_PROPS, slot = code % VF_RC_MAX_PROPS;
  if (kind == VF_IN_P) return P[slot];
  if (kind == VF_IN_G) return G[slot];
  if (kind == VF_IN_M) return vf_x_label(P[slot]);
  if (kind == VF_IN_A) return A[slot];
  return C[slot * 4 + (kind - VF_IN_RED)];
}
/* The row of range_out that applies: the first of `rules` rules whose `terms` closed
   intervals [lo, hi] all hold their inputs (a NaN input is in no interval), else row
   `rules`, the default. Unused terms of a rule repeat its first one. */
VF_FN vf_int vf_range_row(VF_CONSTANT const RaycastParams* p, const float* P, const float* G,
                          const float* A, const float* C, vf_int rules, vf_int terms) {
  for (vf_int r = 0; r < rules; ++r) {
    vf_int ok = 1;
    for (vf_int t = 0; t < terms; ++t) {
      const float x = vf_decision_input(P, G, A, C, p->range_in[r][t]);
      ok = ok && x >= p->range_lo[r][t] && x <= p->range_hi[r][t];
    }
    if (ok) return r;
  }
  return rules;
}

#endif
