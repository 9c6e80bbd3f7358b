/* Shading functions of a sample, shared by kernels/raycast.cl, kernels/raycast_packet.cl and
   the reference (docs/fusion.md "Shading functions"): Phong with directional and point lights
   and light attenuation, the hybrid surface + volume material and depth cueing, lane-generic
   in phong_ops.h (vf_shade_rgba here for one sample; emission-only compositing is
   vf_accumulate's). The normal is taken from the gradient and turned to face the viewer. Phong
   takes the material's surface coefficients k (VfSurface): a slot's own (vf_slot_surface), a mix of
   the slots' (vf_mix_surface) or the cluster's. Arguments named `point` / `atten` / `per_slot` are
   build-time constants in the kernel. */
#ifndef VOXFUSE_SHADING_H
#define VOXFUSE_SHADING_H

#include "raycast_shared.h"

/* Phong's surface coefficients of a material (docs/fusion.md "Notation": m_i carries k_a, k_d,
   k_s and the shininess). */
typedef struct {
  float ka, kd, ks, shininess;
} VfSurface;

/* The cluster's coefficients (every slot's without per-slot surfaces). */
VF_FN VfSurface vf_cluster_surface(VF_CONSTANT const RaycastParams* p) {
  VfSurface k;
  k.ka = p->ka;
  k.kd = p->kd;
  k.ks = p->ks;
  k.shininess = p->shininess;
  return k;
}
/* Slot i's coefficients when `per_slot`, else the cluster's. */
VF_FN VfSurface vf_slot_surface(VF_CONSTANT const RaycastParams* p, vf_int per_slot, vf_int i) {
  if (!per_slot) return vf_cluster_surface(p);
  VfSurface k;
  k.ka = p->surface[i][0];
  k.kd = p->surface[i][1];
  k.ks = p->surface[i][2];
  k.shininess = p->surface[i][3];
  return k;
}
/* sum_i w_i k_i over n slots when `per_slot`, else the cluster's (every decision's weights
   are >= 0, so are the mixed coefficients). */
VF_FN VfSurface vf_mix_surface(VF_CONSTANT const RaycastParams* p, vf_int per_slot, const float* w,
                               vf_int n) {
  if (!per_slot) return vf_cluster_surface(p);
  float c[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  for (vf_int i = 0; i < n; ++i)
    for (vf_int e = 0; e < 4; ++e) c[e] += w[i] * p->surface[i][e];
  VfSurface k;
  k.ka = c[0];
  k.kd = c[1];
  k.ks = c[2];
  k.shininess = c[3];
  return k;
}

/* The shading functions, written once for one lane and for packets (vf_shade_sample). */
/* The lane macros, the code over them, their end: in this order. */
/* clang-format off */
#include "lane_one.h"
#include "phong_ops.h"
#include "lane_end.h"
/* clang-format on */

/* Material m shaded by model `model` (VF_SHADE_*) with the coefficients k and the gradient g,
   `point` / `atten` / `cue` as vf_shade_sample takes them, for a sample at world position
   wpos and depth `depth` seen along -view; opacity kept. */
VF_FN VfRgba vf_shade_rgba(VF_CONSTANT const RaycastParams* p, vf_int model, vf_int point,
                           vf_int atten, vf_int cue, VfRgba m, VfSurface k, VfVec3 g, VfVec3 view,
                           VfVec3 wpos, float depth) {
  VfView v;
  v.vx = view.x, v.vy = view.y, v.vz = view.z;
  if ((model == VF_SHADE_PHONG || model == VF_SHADE_HYBRID) && m.a > 0.0f) vf_half_vectors(p, &v);
  VfPlace at;
  at.x = wpos.x, at.y = wpos.y, at.z = wpos.z, at.depth = depth;
  float r = m.r, gg = m.g, b = m.b;
  vf_shade_sample(p, model, point, atten, cue, k.ka, k.kd, k.ks, k.shininess, m.a, &r, &gg, &b, g.x,
                  g.y, g.z, &v, &at);
  return vf_rgba(r, gg, b, m.a);
}

/* Phong alone (no depth cue), with point lights and attenuation as asked. */
VF_FN VfRgba vf_phong_lit(VF_CONSTANT const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g,
                          VfVec3 view, VfVec3 x, float depth, vf_int point, vf_int atten) {
  return vf_shade_rgba(p, VF_SHADE_PHONG, point, atten, 0, m, k, g, view, x, depth);
}

#endif
