/* voxfuse: expanded at every inclusion */
/* The user decisions' per-sample code, written once for every traversal: the expression
   helpers, the OPP index and MPP weights of an expression's value, and the range table's rule
   (the second paper's Eqs. 6-7). Included by decision.h with one lane (vf_x_*, vf_range_row:
   the one-ray kernel and the scalar reference) and by kernels/raycast_packet.cl with
   VF_PACKET lanes (vfp_x_*, vfp_range_row), between
   lane_one.h or lane_packet.h and lane_end.h (common/lane_ops.h lists the lane macros).
   Needs RaycastParams and VF_RC_MAX_PROPS (raycast_shared.h). No include guard. */

/* Input kinds of a range interval: `code` = kind * VF_RC_MAX_PROPS + slot. */
#ifndef VF_IN_P
#define VF_IN_P 0   /* property v_i */
#define VF_IN_G 1   /* gradient magnitude |g_i| */
#define VF_IN_M 2   /* material index (label): v_i rounded to the nearest integer */
#define VF_IN_A 3   /* opacity of the material (MF, SF) or of the shaded colour (CF) */
#define VF_IN_RED 4 /* its red, green and blue: C holds 4 values (rgba) per input */
#define VF_IN_GREEN 5
#define VF_IN_BLUE 6
#endif

/* --- expression helpers (host/render/decision/decision_expr.cpp emits calls to them as
   VF_X(name), literals as VF_XF(x); the scalar reference interprets the same tree with the
   one-lane instance): every value is a float, truth is "non-zero and not NaN" --- */
VF_FN VF_LI VF_L(x_t)(VF_LF x) {
  return (x < 0.0f) | (x > 0.0f);
}
VF_FN VF_LF VF_L(x_b)(VF_LI c) {
  return VF_LSEL((VF_LF)0.0f, (VF_LF)1.0f, c);
}
VF_FN VF_LF VF_L(x_lt)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(a < b);
}
VF_FN VF_LF VF_L(x_le)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(a <= b);
}
VF_FN VF_LF VF_L(x_gt)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(a > b);
}
VF_FN VF_LF VF_L(x_ge)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(a >= b);
}
VF_FN VF_LF VF_L(x_eq)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(a == b);
}
VF_FN VF_LF VF_L(x_ne)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(VF_LNOT(a == b));
}
VF_FN VF_LF VF_L(x_and)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(VF_L(x_t)(a) & VF_L(x_t)(b));
}
VF_FN VF_LF VF_L(x_or)(VF_LF a, VF_LF b) {
  return VF_L(x_b)(VF_L(x_t)(a) | VF_L(x_t)(b));
}
VF_FN VF_LF VF_L(x_not)(VF_LF a) {
  return VF_L(x_b)(VF_LNOT(VF_L(x_t)(a)));
}
/* c ? a : b with both sides evaluated (they are pure); a NaN condition takes b. */
VF_FN VF_LF VF_L(x_sel)(VF_LF c, VF_LF a, VF_LF b) {
  return VF_LSEL(b, a, VF_L(x_t)(c));
}
VF_FN VF_LF VF_L(x_abs)(VF_LF a) {
  return VF_LSEL(a, -a, a < 0.0f);
}
VF_FN VF_LF VF_L(x_min)(VF_LF a, VF_LF b) {
  return VF_L(min)(a, b);
}
VF_FN VF_LF VF_L(x_max)(VF_LF a, VF_LF b) {
  return VF_L(max)(a, b);
}
VF_FN VF_LF VF_L(x_clamp)(VF_LF x, VF_LF lo, VF_LF hi) {
  return VF_L(min)(VF_L(max)(x, lo), hi);
}
/* Material index m_i of a label object: its value rounded to the nearest integer. */
VF_FN VF_LF VF_L(x_label)(VF_LF v) {
  return VF_L(floor)(v + 0.5f);
}

/* OPP: the expression's value is a 1-based index, rounded to the nearest integer and
   clamped to 1..n; returned 0-based. NaN (and anything below 1.5) gives the first input. Only
   values inside the range are converted to an integer. */
VF_FN VF_LI VF_L(x_index)(VF_LF v, vf_int n) {
  const VF_LI low = VF_LNOT(v >= 1.5f), high = VF_LNOT(v < (float)n - 0.5f);
  const VF_LF in = VF_LSEL(v, (VF_LF)1.0f, low | high);
  VF_LI j = VF_LCVT_I(VF_L(floor)(in + 0.5f)) - 1;
  j = VF_LSEL(j, (VF_LI)(n - 1), high);
  return VF_LSEL(j, (VF_LI)0, low);
}

/* MPP: negative and NaN weights count as 0, the rest are normalised to sum 1; when none is
   positive (or their sum overflows) the decision falls back to max-property on x, the
   method's own input (one-hot of the argmax, the first on a tie). */
VF_FN void VF_L(x_weights)(const VF_LF* x, vf_int n, VF_LF* w) {
  VF_LF sum = 0.0f;
  for (vf_int i = 0; i < n; ++i) {
    w[i] = VF_LSEL((VF_LF)0.0f, w[i], w[i] > 0.0f);
    sum += w[i];
  }
  const VF_LI none = VF_LNOT((sum > 0.0f) & (sum <= 3.4e38f));
  VF_LI j = (VF_LI)0;
  VF_LF best = x[0];
  for (vf_int i = 1; i < n; ++i) {
    const VF_LI up = x[i] > best;
    j = VF_LSEL(j, (VF_LI)i, up);
    best = VF_LSEL(best, x[i], up);
  }
  const VF_LF inv = 1.0f / VF_LSEL(sum, (VF_LF)1.0f, none);
  for (vf_int i = 0; i < n; ++i)
    w[i] = VF_LSEL(w[i] * inv, VF_LSEL((VF_LF)0.0f, (VF_LF)1.0f, j == i), none);
}

/* --- range table --- */
/* Input `code` of one sample per lane. */
VF_FN VF_LF VF_L(decision_input)(const VF_LF* P, const VF_LF* G, const VF_LF* A, const VF_LF* C,
                                 vf_int code) {
  const vf_int kind = code / VF_RC_MAX_PROPS, slot = code % VF_RC_MAX_PROPS;
  if (kind == VF_IN_P) return P[slot];
  if (kind == VF_IN_G) return G[slot];
  if (kind == VF_IN_M) return VF_L(x_label)(P[slot]);
  if (kind == VF_IN_A) return A[slot];
  return C[slot * 4 + (kind - VF_IN_RED)];
}

/* Per lane, the row of range_out that applies: the first of `rules` rules whose `terms`
   closed intervals [lo, hi] all hold their inputs (a NaN input is in no interval), else row
   `rules`, the default. Unused terms of a rule repeat its first one. */
VF_FN VF_LI VF_L(range_row)(VF_CONSTANT const RaycastParams* p, const VF_LF* P, const VF_LF* G,
                            const VF_LF* A, const VF_LF* C, vf_int rules, vf_int terms) {
  VF_LI row = (VF_LI)rules;
  VF_LI open = (VF_LI)1 == (VF_LI)1; /* every lane: no rule has held yet */
  for (vf_int r = 0; r < rules && VF_LANY(open); ++r) {
    VF_LI ok = open;
    for (vf_int t = 0; t < terms; ++t) {
      const VF_LF x = VF_L(decision_input)(P, G, A, C, p->range_in[r][t]);
      ok = ok & (x >= p->range_lo[r][t]) & (x <= p->range_hi[r][t]);
    }
    row = VF_LSEL(row, (VF_LI)r, ok);
    open = open & VF_LNOT(ok);
  }
  return row;
}
