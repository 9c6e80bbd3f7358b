/* Shading functions of a sample, shared by kernels/raycast.cl and the reference (docs/fusion.md
   "Shading functions"): Phong with directional lights (the default, vf_phong), Phong with
   point lights and / or light attenuation (vf_phong_lit), the hybrid surface + volume
   material (vf_hybrid), depth cueing (vf_depth_cue) and the additive compositing of
   emission-only shading (vf_emit). The normal is taken from the gradient and turned to face
   the viewer. Phong takes the material's surface coefficients k (VfSurface): a slot's own
   (vf_slot_surface), a mix of the slots' (vf_mix_surface) or the cluster's. Arguments named
   `point` / `atten` / `per_slot` are build-time constants in the kernel. */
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

/* x^s for x in [0, 1]: by repeated squaring when s is a whole number up to 1024 (the usual
   case; exact to rounding and ~8% of a shaded frame cheaper than exp2(s log2 x)), else vf_powf. */
VF_FN float vf_pow_shininess(float x, float s) {
  const vf_int e0 = (vf_int)s;
  if ((float)e0 != s || e0 < 0 || e0 > 1024) return vf_powf(x, s);
  float r = 1.0f, b = x;
  for (vf_int e = e0; e > 0; e >>= 1) {
    if (e & 1) r *= b;
    b *= b;
  }
  return r;
}

/* vf_phong_core: Phong with directional lights, written once for one lane and for packets. */
/* The lane macros, the code over them, their end: in this order. */
/* clang-format off */
#include "lane_one.h"
#include "phong_ops.h"
#include "lane_end.h"
/* clang-format on */

/* Each light's unit half vector H = (L + V) / |L + V| (0 where L = -V), as the packet kernel
   takes them once per ray. */
VF_FN void vf_half_vectors(VF_CONSTANT const RaycastParams* p, VfVec3 view, float* hx, float* hy,
                           float* hz) {
  for (vf_int l = 0; l < p->lights; ++l) {
    const VfVec3 h = vf_add(vf_load3(p->light_dir[l]), view);
    const float hl = vf_length(h);
    const vf_int some = hl > 1e-20f;
    const float inv = 1.0f / hl;
    hx[l] = some ? h.x * inv : 0.0f;
    hy[l] = some ? h.y * inv : 0.0f;
    hz[l] = some ? h.z * inv : 0.0f;
  }
}

/* Phong (vf_phong_core) of material m with the coefficients k; opacity kept. */
VF_FN VfRgba vf_phong(VF_CONSTANT const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g,
                      VfVec3 view) {
  if (!(m.a > 0.0f)) return m; /* an invisible sample needs no light */
  float hx[VF_RC_MAX_LIGHTS], hy[VF_RC_MAX_LIGHTS], hz[VF_RC_MAX_LIGHTS];
  vf_half_vectors(p, view, hx, hy, hz);
  float r = m.r, gg = m.g, b = m.b;
  vf_phong_core(p, k.ka, k.kd, k.ks, k.shininess, &r, &gg, &b, g.x, g.y, g.z, view.x, view.y,
                view.z, hx, hy, hz);
  return vf_rgba(r, gg, b, m.a);
}

/* att(d) = 1 / (a + b d + c d^2), never above 1 / a's floor of 1e-6. */
VF_FN float vf_attenuation(VF_CONSTANT const RaycastParams* p, float d) {
  return 1.0f / vf_max(p->atten[0] + d * (p->atten[1] + d * p->atten[2]), 1e-6f);
}

/* Phong as above with, when `point`, lights whose light_dir[l][3] is 1 placed at light_dir[l]
   (world mm; L = normalize(light - x), d = |light - x|) next to directional ones (w = 0,
   d = the sample's depth along the view direction), and when `atten`, each light's
   contribution scaled by att(d). x is the sample's world position. */
VF_FN VfRgba vf_phong_lit(VF_CONSTANT const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g,
                          VfVec3 view, VfVec3 x, float depth, vf_int point, vf_int atten) {
  if (!(m.a > 0.0f)) return m;
  const float len = vf_length(g);
  VfVec3 n = len > 1e-20f ? vf_scale(g, 1.0f / len) : view;
  if (vf_dot(n, view) < 0.0f) n = vf_scale(n, -1.0f);
  float r = k.ka * m.r, gg = k.ka * m.g, b = k.ka * m.b;
  for (vf_int l = 0; l < p->lights; ++l) {
    VfVec3 L = vf_load3(p->light_dir[l]);
    float d = depth;
    if (point) {
      const float w = p->light_dir[l][3]; /* 1: a position, 0: a direction */
      const VfVec3 t = vf_add(L, vf_scale(x, -w));
      const float tl = vf_length(t);
      L = tl > 1e-20f ? vf_scale(t, 1.0f / tl) : view;
      d = w * tl + (1.0f - w) * depth;
    }
    const float a = atten ? vf_attenuation(p, d) : 1.0f;
    const float diff = k.kd * vf_max(vf_dot(n, L), 0.0f);
    const VfVec3 h = vf_add(L, view);
    const float hl = vf_length(h);
    const float nh = hl > 1e-20f ? vf_max(vf_dot(n, h) / hl, 0.0f) : 0.0f;
    const float spec = k.ks * vf_pow_shininess(nh, k.shininess);
    r += a * p->light_col[l][0] * (diff * m.r + spec);
    gg += a * p->light_col[l][1] * (diff * m.g + spec);
    b += a * p->light_col[l][2] * (diff * m.b + spec);
  }
  return vf_rgba(vf_clamp01(r), vf_clamp01(gg), vf_clamp01(b), m.a);
}

/* The second paper's hybrid (surface + volume) material: the lit surface colour where the
   gradient is strong, the material's own emission in homogeneous interiors,
   C = (1 - s) c + s lit, s = clamp(|g| / hybrid_gradient, 0, 1). */
VF_FN VfRgba vf_hybrid(VF_CONSTANT const RaycastParams* p, VfRgba m, VfVec3 g, VfRgba lit) {
  const float s = vf_clamp01(vf_length(g) * p->hybrid_inv_g);
  return vf_rgba(m.r + s * (lit.r - m.r), m.g + s * (lit.g - m.g), m.b + s * (lit.b - m.b), m.a);
}

/* Depth cueing: the colour blends toward the background's with the sample's depth along the
   view direction, by cue_strength * clamp((depth - near) / (far - near), 0, 1). */
VF_FN VfRgba vf_depth_cue(VF_CONSTANT const RaycastParams* p, VfRgba m, float depth) {
  const float f = p->cue[2] * vf_clamp01((depth - p->cue[0]) * p->cue[1]);
  return vf_rgba(m.r + f * (p->background[0] - m.r), m.g + f * (p->background[1] - m.g),
                 m.b + f * (p->background[2] - m.b), m.a);
}

/* Emission only: a segment of length_ratio reference lengths adds c alpha length_ratio, with
   no absorption of what lies behind it; the accumulated alpha still records coverage (for the
   alpha channel and depth) but dims nothing. */
VF_FN void vf_emit(VfRgba* acc, VfRgba s, float length_ratio) {
  const float e = vf_max(s.a, 0.0f) * length_ratio;
  acc->r += e * s.r;
  acc->g += e * s.g;
  acc->b += e * s.b;
  acc->a += (1.0f - acc->a) * vf_correct_alpha(s.a, length_ratio);
}

#endif
