/* Shading functions of a sample, shared by kernels/raycast.cl and the reference: Phong with
   directional lights, the normal taken from the gradient and turned to face the viewer. */
#ifndef VOXFUSE_SHADING_H
#define VOXFUSE_SHADING_H

#include "raycast_shared.h"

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

/* k_a c + sum_lights I_l (k_d c max(N.L, 0) + k_s max(N.H, 0)^shininess); opacity kept.
   A zero gradient (homogeneous interior) gets N = V, i.e. it is lit as if facing the eye. */
VF_FN VfRgba vf_phong(VF_CONSTANT const RaycastParams* p, VfRgba m, VfVec3 g, VfVec3 view) {
  if (!(m.a > 0.0f)) return m; /* an invisible sample needs no light */
  const float len = vf_length(g);
  VfVec3 n = len > 1e-20f ? vf_scale(g, 1.0f / len) : view;
  if (vf_dot(n, view) < 0.0f) n = vf_scale(n, -1.0f);
  float r = p->ka * m.r, gg = p->ka * m.g, b = p->ka * m.b;
  for (vf_int l = 0; l < p->lights; ++l) {
    const VfVec3 L = vf_load3(p->light_dir[l]);
    const float diff = p->kd * vf_max(vf_dot(n, L), 0.0f);
    const VfVec3 h = vf_add(L, view);
    const float hl = vf_length(h);
    const float nh = hl > 1e-20f ? vf_max(vf_dot(n, h) / hl, 0.0f) : 0.0f;
    const float spec = p->ks * vf_pow_shininess(nh, p->shininess);
    r += p->light_col[l][0] * (diff * m.r + spec);
    gg += p->light_col[l][1] * (diff * m.g + spec);
    b += p->light_col[l][2] * (diff * m.b + spec);
  }
  return vf_rgba(vf_clamp01(r), vf_clamp01(gg), vf_clamp01(b), m.a);
}

#endif
