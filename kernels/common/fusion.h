/* Per-sample transfer functions and fusion methods, shared by kernels/raycast.cl and the
   reference (docs/fusion.md gives the semantics). The includer first defines the variant hooks
     vf_decide_opp(p, s, x, a, c, n) -> index, vf_decide_mpp(p, s, x, a, c, n, w),
     vf_shade(p, m, k, g, s) (k: the material's VfSurface), vf_surfaces_on(p) -> per-slot
     surface coefficients in force
   (the kernel with #if on its -D options, the reference with a switch), so each method below
   reads like its row of the table and compiles to straight-line code in each kernel. */
#ifndef VOXFUSE_FUSION_H
#define VOXFUSE_FUSION_H

#include "decision.h"
#include "raycast_shared.h"
#include "shading.h"

/* --- Surface coefficients: slot i's own, or mixed by weights w (without per-slot surfaces
   both are the cluster's, and the kernel computes no mix) --- */
VF_FN VfSurface vf_surface_of(VF_CONSTANT const RaycastParams* p, vf_int i) {
  return vf_slot_surface(p, vf_surfaces_on(p), i);
}
VF_FN VfSurface vf_surface_mix(VF_CONSTANT const RaycastParams* p, const float* w, vf_int n) {
  return vf_mix_surface(p, vf_surfaces_on(p), w, n);
}

/* --- Decision functions on n inputs x (properties, |g|, opacities): vf_argmax, vf_onehot and
   vf_proportional are common/lane_ops.h's, one lane wide --- */

/* --- 1D transfer functions: table `slot` of VF_TF_SIZE rgba entries over tf_range --- */
VF_FN VfRgba vf_tf_lookup(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                          vf_int slot, float v) {
  const float lo = p->tf_range[slot][0], scale = p->tf_range[slot][1]; /* no divide per sample */
  const float x = vf_min(vf_max((v - lo) * scale, 0.0f), (float)(VF_TF_SIZE - 1));
  const vf_int i = (vf_int)vf_min(x, (float)(VF_TF_SIZE - 2)); /* x >= 0: truncation floors */
  const float f = x - (float)i;
  const VF_GLOBAL float* e = tf + ((long)slot * VF_TF_SIZE + i) * 4;
  return vf_rgba(e[0] + f * (e[4] - e[0]), e[1] + f * (e[5] - e[1]), e[2] + f * (e[6] - e[2]),
                 e[3] + f * (e[7] - e[3]));
}

/* --- The first paper's transfer functions over probability slots (section 4.3): Eqs. 6, 7
   and 9 lane-generic in material_ops.h, here for one sample --- */
/* clang-format off */
#include "lane_one.h"
#include "material_ops.h"
#include "lane_end.h"
/* clang-format on */
/* Eq. 7: C_s = sum C_k p_k, alpha_s = sum alpha_k p_k. */
VF_FN VfRgba vf_composed(VF_CONSTANT const RaycastParams* p, const float* prob, vf_int n) {
  VfRgba c;
  vf_mat_composed(p, prob, n, &c.r, &c.g, &c.b, &c.a);
  return c;
}
/* Eq. 6: the class decision's material j (the first on a tie) and its colour and opacity. */
VF_FN VfRgba vf_class_decision(VF_CONSTANT const RaycastParams* p, const VfSample* s, vf_int n,
                               vf_int* j) {
  VfRgba c;
  *j = vf_mat_class(p, s->v, s->prev, s->dt_vox, n, &c.r, &c.g, &c.b, &c.a);
  return c;
}
/* The surface of a first-paper sample: the class decision's material j (`fusion`, a
   build-time constant in the kernel), else (composed, gradient) the materials' coefficients
   mixed by p_k / sum p_k (vf_proportional; a sample with sum p_k = 0 is transparent). */
VF_FN VfSurface vf_material_surface(VF_CONSTANT const RaycastParams* p, const VfSample* s, vf_int n,
                                    vf_int fusion, vf_int j) {
  if (fusion == VF_FUSION_CLASS || !vf_surfaces_on(p)) return vf_surface_of(p, j);
  float w[VF_RC_MAX_PROPS];
  vf_proportional(s->v, n, w);
  return vf_surface_mix(p, w, n);
}

/* The three first-paper pipelines: material (unshaded), then shaded with the density
   gradient g[0]. The kernel fetches g[0] only for visible samples. */
VF_FN VfRgba vf_mat_gradient(VF_CONSTANT const RaycastParams* p, const VfSample* s, vf_int n) {
  VfRgba m = vf_composed(p, s->v, n);
  m.a *= vf_mat_gradient_weight(p, s->gmag[0]); /* Eq. 8 */
  return m;
}
VF_FN VfRgba vf_fuse_composed(VF_CONSTANT const RaycastParams* p, const VfSample* s, vf_int n) {
  const VfSurface k = vf_material_surface(p, s, n, VF_FUSION_COMPOSED, 0);
  return vf_shade(p, vf_composed(p, s->v, n), k, s->g[0], s);
}
VF_FN VfRgba vf_fuse_gradient(VF_CONSTANT const RaycastParams* p, const VfSample* s, vf_int n) {
  const VfSurface k = vf_material_surface(p, s, n, VF_FUSION_GRADIENT, 0);
  return vf_shade(p, vf_mat_gradient(p, s, n), k, s->g[0], s);
}
VF_FN VfRgba vf_fuse_class(VF_CONSTANT const RaycastParams* p, const VfSample* s, vf_int n) {
  vf_int j;
  const VfRgba m = vf_class_decision(p, s, n, &j);
  return vf_shade(p, m, vf_surface_of(p, j), s->g[0], s);
}

#endif
