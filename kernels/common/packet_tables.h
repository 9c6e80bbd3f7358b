/* The packet kernel's tables (kernels/raycast_packet.cl): the channels' transfer functions
   (host/render/raycast/raycast_packet.cpp's planar layout, 4 planes of VF_TF_SIZE a slot),
   the OPP decisions of the table pipeline (PF-OPP, MF-OPP and CF-OPP), the colours a user's
   decision reads, and the Phong coefficients of a sample, lane-wise. After the lane code
   (common/decision_lanes.h's vfp_range_row). */
#ifndef VOXFUSE_PACKET_TABLES_H
#define VOXFUSE_PACKET_TABLES_H

#include "packet_gather.h"
#include "shading.h" /* VfSurface, vf_slot_surface, vf_cluster_surface */
/* Phong's coefficients per lane (common/shading.h's VfSurface lane-wise). */
typedef struct {
  vfloat ka, kd, ks, shininess;
} VfpSurface;
/* The same coefficients k in every lane. */
VF_FN VfpSurface vfp_surface(VfSurface k) {
  VfpSurface s;
  s.ka = k.ka, s.kd = k.kd, s.ks = k.ks, s.shininess = k.shininess;
  return s;
}
#ifndef VF_SURFACES
#define VF_SURFACES 0
#endif
/* The chosen slot j's coefficients per lane under -D VF_SURFACES=1 (vf_slot_surface
   lane-wise), else the cluster's. */
VF_FN VfpSurface vfp_chosen_surface(__constant const RaycastParams* p, vint j) {
  VfpSurface s = vfp_surface(vf_slot_surface(p, VF_SURFACES, 0));
  for (int k = 1; VF_SURFACES && k < VF_NPROPS; ++k) {
    const vint on = j == k;
    s.ka = select(s.ka, (vfloat)p->surface[k][0], on);
    s.kd = select(s.kd, (vfloat)p->surface[k][1], on);
    s.ks = select(s.ks, (vfloat)p->surface[k][2], on);
    s.shininess = select(s.shininess, (vfloat)p->surface[k][3], on);
  }
  return s;
}
/* sum_i w_i k_i per lane under -D VF_SURFACES=1 (vf_mix_surface lane-wise: the same sums in
   the same order), else the cluster's. */
VF_FN VfpSurface vfp_mixed_surface(__constant const RaycastParams* p, const vfloat* w) {
  if (!VF_SURFACES) return vfp_surface(vf_cluster_surface(p));
  vfloat c[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  for (int i = 0; i < VF_NPROPS; ++i)
    for (int e = 0; e < 4; ++e) c[e] += w[i] * p->surface[i][e];
  VfpSurface s;
  s.ka = c[0], s.kd = c[1], s.ks = c[2], s.shininess = c[3];
  return s;
}

/* vf_tf_lookup's opacity of table `slot` (planar, 4 planes of VF_TF_SIZE a slot) at x with
   the table's range lo, scale per lane: the lower entry e (within the slot), the fraction f
   and the opacity a. */
VF_FN void vfp_tf_alpha_at(const __global float* tf, vint slot, vfloat x, vfloat lo, vfloat scale,
                           vint* e, vfloat* f, vfloat* a) {
  const vfloat t = vfp_min(vfp_max((x - lo) * scale, (vfloat)0.0f), (vfloat)(VF_TF_SIZE - 1));
  *e = vf_cvt_i(vfp_min(t, (vfloat)(VF_TF_SIZE - 2)));
  *f = t - vf_cvt_f(*e);
  vfloat a0, a1;
  vfp_gather2(tf + 3 * VF_TF_SIZE, *e + slot * (4 * VF_TF_SIZE), &a0, &a1);
  *a = a0 + *f * (a1 - a0);
}
/* The same for one slot k in every lane. */
VF_FN void vfp_tf_alpha(__constant const RaycastParams* p, const __global float* tf, int k,
                        vfloat x, vint* e, vfloat* f, vfloat* a) {
  vfp_tf_alpha_at(tf, (vint)k, x, (vfloat)p->tf_range[k][0], (vfloat)p->tf_range[k][1], e, f, a);
}
/* Colour (r, g, b) of table entry e (lanes' own, within the planar table) at fraction f. */
VF_FN void vfp_tf_colour(const __global float* tf, vint e, vfloat f, vfloat* r, vfloat* g,
                         vfloat* b) {
  vfloat r0, r1, g0, g1, b0, b1;
  vfp_gather2(tf, e, &r0, &r1);
  vfp_gather2(tf + VF_TF_SIZE, e, &g0, &g1);
  vfp_gather2(tf + 2 * VF_TF_SIZE, e, &b0, &b1);
  *r = r0 + f * (r1 - r0);
  *g = g0 + f * (g1 - g0);
  *b = b0 + f * (b1 - b0);
}
/* The materials' rgba, 4 a slot (what a user decision's red1, ... read), from each slot's
   table entry e (within the slot), fraction f and opacity a. */
VF_FN void vfp_decision_rgba(const __global float* tf, const vint* e, const vfloat* f,
                             const vfloat* a, vfloat* C) {
  for (int k = 0; k < VF_NPROPS; ++k) {
    vfp_tf_colour(tf, e[k] + k * (4 * VF_TF_SIZE), f[k], &C[4 * k], &C[4 * k + 1], &C[4 * k + 2]);
    C[4 * k + 3] = a[k];
  }
}
/* C, the colours a decision reads: under -D VF_DECISION_COLOURS=1 the materials', else none. */
#if VF_DECISION_COLOURS
#define VF_DECISION_RGBA(C, e, f, a) \
  vfloat C[4 * VF_NPROPS];           \
  vfp_decision_rgba(tf, e, f, a, C)
#else
#define VF_DECISION_RGBA(C, e, f, a) const vfloat* C = 0
#endif

#if VF_DECISION == VF_DECISION_EXPR && defined(VF_EXPR_OPP)
/* An OPP expression's slot per lane (vf_decide_opp's), without contraction into fma as
   there: P the properties, G the gradient magnitudes, A the opacities (what the method's
   expression may read; never colours on packets). */
VF_FN vint vfp_expr_slot(const vfloat* P, const vfloat* G, const vfloat* A, const vfloat* C) {
#pragma OPENCL FP_CONTRACT OFF
  return vfp_x_index(VF_EXPR_OPP(P, G, A, C), VF_NPROPS);
}
#endif
#if VF_DECISION == VF_DECISION_EXPR && defined(VF_EXPR_MPP)
/* An MPP expression's weights per lane (vf_decide_mpp's), x the method's own input. */
VF_FN void vfp_expr_weights(const vfloat* P, const vfloat* G, const vfloat* A, const vfloat* C,
                            const vfloat* x, vfloat* w) {
#pragma OPENCL FP_CONTRACT OFF
  VF_EXPR_MPP(P, G, A, C, w);
  vfp_x_weights(x, VF_NPROPS, w);
}
#endif
#if VF_DECISION == VF_DECISION_RANGES
/* An OPP range table's slot per lane: column 0 of its row of range_out. */
VF_FN vint vfp_range_slot(__constant const RaycastParams* p, vint row) {
  vint j = (vint)(int)p->range_out[VF_RANGE_RULES][0];
  for (int r = 0; r < VF_RANGE_RULES; ++r) j = select(j, (vint)(int)p->range_out[r][0], row == r);
  return j;
}
#endif

#if VF_TABLE_PIPELINE
/* The table pipeline's slot j per lane and its opacity lookup (the entry e within the planar
   table, the fraction f, the opacity a). The OPP decision (max; proportional is max for OPP):
   PF on the values v, MF on the materials' opacities; the first slot on a tie, as vf_argmax;
   fixed: the slot p->decision_index, whatever the method; a range table's or an expression's
   slot, every slot's opacity first (MF's rules may read them). */
VF_FN vint vfp_table_pick(__constant const RaycastParams* p, const __global float* tf,
                          const vfloat* v, vint* e, vfloat* f, vfloat* a) {
  vint j = 0;
  *e = 0, *f = 0.0f, *a = 0.0f;
#if VF_DECISION == VF_DECISION_FIXED
  const int jf = p->decision_index;
  j = (vint)jf;
  vfloat x = v[0];
  for (int k = 1; k < VF_NPROPS; ++k) x = k == jf ? v[k] : x;
  vfp_tf_alpha_at(tf, j, x, (vfloat)p->tf_range[jf][0], (vfloat)p->tf_range[jf][1], e, f, a);
#elif VF_DECISION == VF_DECISION_RANGES || VF_DECISION == VF_DECISION_EXPR
  vint ek[VF_NPROPS];
  vfloat fk[VF_NPROPS], ak[VF_NPROPS];
  for (int k = 0; k < VF_NPROPS; ++k) vfp_tf_alpha(p, tf, k, v[k], &ek[k], &fk[k], &ak[k]);
  VF_DECISION_RGBA(C, ek, fk, ak); /* the materials' colours, if the rules read them */
#if VF_DECISION == VF_DECISION_RANGES
  j = vfp_range_slot(p, vfp_range_row(p, v, v, ak, C, VF_RANGE_RULES, VF_RANGE_TERMS));
#else
  j = vfp_expr_slot(v, v, ak, C);
#endif
  *e = ek[0], *f = fk[0], *a = ak[0];
  for (int k = 1; k < VF_NPROPS; ++k) {
    const vint on = j == k;
    *e = select(*e, ek[k], on), *f = select(*f, fk[k], on), *a = select(*a, ak[k], on);
  }
#elif VF_NPROPS > 1 && VF_FUSION == VF_FUSION_MF_OPP
  for (int k = 0; k < VF_NPROPS; ++k) {
    vint ek;
    vfloat fk, ak;
    vfp_tf_alpha(p, tf, k, v[k], &ek, &fk, &ak);
    const vint up = k == 0 ? (vint)-1 : ak > *a;
    j = select(j, (vint)k, up);
    *e = select(*e, ek, up);
    *f = select(*f, fk, up);
    *a = select(*a, ak, up);
  }
#else
  vfloat x = v[0];
  for (int k = 1; k < VF_NPROPS; ++k) {
    const vint up = v[k] > x;
    j = select(j, (vint)k, up);
    x = select(x, v[k], up);
  }
  vfloat vlo = p->tf_range[0][0], vscale = p->tf_range[0][1];
  for (int k = 1; k < VF_NPROPS; ++k) {
    vlo = select(vlo, (vfloat)p->tf_range[k][0], j == k);
    vscale = select(vscale, (vfloat)p->tf_range[k][1], j == k);
  }
  vfp_tf_alpha_at(tf, j, x, vlo, vscale, e, f, a);
#endif
  *e += j * (4 * VF_TF_SIZE);
  return j;
}
#endif

/* A sample's Phong coefficients per lane (vf_material_surface's): the chosen slot's or the
   class decision's material `pick`, or composed the materials' mixed by proportional weights
   of their probabilities v. */
VF_FN VfpSurface vfp_sample_surface(__constant const RaycastParams* p, const vfloat* v, vint pick) {
#if VF_FUSION == VF_FUSION_CLASS || !VF_MATERIALS
  return vfp_chosen_surface(p, pick);
#elif VF_SURFACES
  vfloat wk[VF_NPROPS];
  vfp_proportional(v, VF_NPROPS, wk);
  return vfp_mixed_surface(p, wk);
#else
  return vfp_surface(vf_cluster_surface(p));
#endif
}

#endif
