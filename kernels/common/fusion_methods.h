/* The second paper's nine fusion methods (section 2; docs/fusion.md's table), one small function
   each, over n channel slots with 1D transfer functions (tables 0..n-1, the study's own table
   VF_TF_GLOBAL) and one gradient volume per channel. Needs the hooks of fusion.h; each
   decision gets the sample (its properties s->v and magnitudes s->gmag), the method's own
   input x (what max / proportional read), the opacities a and the colours c as 4 floats
   (rgba) per input (PF, P&GF: x for both, never read). Material i is shaded with slot i's
   surface coefficients (the chosen j's), a mix with the decision's weights w. */
#ifndef VOXFUSE_FUSION_METHODS_H
#define VOXFUSE_FUSION_METHODS_H

#include "fusion.h"

/* Materials m_i = classify_i(v_i) for every channel. */
VF_FN void vf_materials(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                        const VfSample* s, vf_int n, VfRgba* m, float* alpha) {
  for (vf_int i = 0; i < n; ++i) {
    m[i] = vf_tf_lookup(p, tf, i, s->v[i]);
    alpha[i] = m[i].a;
  }
}
/* sum w_i g_i */
VF_FN VfVec3 vf_mix_gradient(const VfSample* s, const float* w, vf_int n) {
  VfVec3 g = vf_vec3(0.0f, 0.0f, 0.0f);
  for (vf_int i = 0; i < n; ++i) g = vf_add(g, vf_scale(s->g[i], w[i]));
  return g;
}

/* 1 PF-OPP / 3 P&GF-OPP: j = f_opp(v) (P&GF: of |g|), then channel j's own pipeline (and
   surface). */
VF_FN VfRgba vf_pf_opp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n, const float* x) {
  const vf_int j = vf_decide_opp(p, s, x, x, x, n);
  return vf_shade(p, vf_tf_lookup(p, tf, j, s->v[j]), vf_surface_of(p, j), s->g[j], s);
}
/* 2 PF-MPP / 4 P&GF-MPP: v = sum w v_i, g = sum w g_i, then the study's TF; the study's
   material is no slot's, so its surface is sum w k_i as well. */
VF_FN VfRgba vf_pf_mpp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n, const float* x) {
  float w[VF_RC_MAX_PROPS];
  vf_decide_mpp(p, s, x, x, x, n, w);
  float v = 0.0f;
  for (vf_int i = 0; i < n; ++i) v += w[i] * s->v[i];
  return vf_shade(p, vf_tf_lookup(p, tf, VF_TF_GLOBAL, v), vf_surface_mix(p, w, n),
                  vf_mix_gradient(s, w, n), s);
}
/* 5 MF-OPP: j = f_opp(alpha of the n materials); shade(m_j, k_j, g_j). */
VF_FN VfRgba vf_mf_opp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n) {
  VfRgba m[VF_RC_MAX_PROPS];
  float a[VF_RC_MAX_PROPS];
  vf_materials(p, tf, s, n, m, a);
  const vf_int j = vf_decide_opp(p, s, a, a, (const float*)m, n);
  return vf_shade(p, m[j], vf_surface_of(p, j), s->g[j], s);
}
/* 6 MF-MPP: m = sum w m_i (colour and opacity), k = sum w k_i, g = sum w g_i,
   shade(m, k, g). */
VF_FN VfRgba vf_mf_mpp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n) {
  VfRgba m[VF_RC_MAX_PROPS], mix = vf_rgba(0.0f, 0.0f, 0.0f, 0.0f);
  float a[VF_RC_MAX_PROPS], w[VF_RC_MAX_PROPS];
  vf_materials(p, tf, s, n, m, a);
  vf_decide_mpp(p, s, a, a, (const float*)m, n, w);
  for (vf_int i = 0; i < n; ++i) {
    mix.r += w[i] * m[i].r;
    mix.g += w[i] * m[i].g;
    mix.b += w[i] * m[i].b;
    mix.a += w[i] * m[i].a;
  }
  return vf_shade(p, mix, vf_surface_mix(p, w, n), vf_mix_gradient(s, w, n), s);
}
/* 7 SF-MPP: RGBA = sum w_i shade(m_i, k_i, g_i), straight colour and opacity mixed
   separately. */
VF_FN VfRgba vf_sf_mpp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n) {
  VfRgba m[VF_RC_MAX_PROPS], mix = vf_rgba(0.0f, 0.0f, 0.0f, 0.0f);
  float a[VF_RC_MAX_PROPS], w[VF_RC_MAX_PROPS];
  vf_materials(p, tf, s, n, m, a);
  vf_decide_mpp(p, s, a, a, (const float*)m, n, w);
  for (vf_int i = 0; i < n; ++i) {
    const VfRgba c = vf_shade(p, m[i], vf_surface_of(p, i), s->g[i], s);
    mix.r += w[i] * c.r;
    mix.g += w[i] * c.g;
    mix.b += w[i] * c.b;
    mix.a += w[i] * c.a;
  }
  return mix;
}
/* 8 CF-OPP: n full pipelines c_i = shade(m_i, k_i, g_i); j = f_opp(alpha of c); RGBA = c_j. */
VF_FN VfRgba vf_cf_opp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n) {
  VfRgba m[VF_RC_MAX_PROPS];
  float a[VF_RC_MAX_PROPS];
  vf_materials(p, tf, s, n, m, a);
  for (vf_int i = 0; i < n; ++i) m[i] = vf_shade(p, m[i], vf_surface_of(p, i), s->g[i], s);
  for (vf_int i = 0; i < n; ++i) a[i] = m[i].a;
  return m[vf_decide_opp(p, s, a, a, (const float*)m, n)];
}
/* 9 CF-MPP: the pipelines' colours mixed as images are, premultiplied by their alpha:
   alpha = sum w_i alpha_i, C = sum w_i alpha_i c_i / alpha. */
VF_FN VfRgba vf_cf_mpp(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* tf,
                       const VfSample* s, vf_int n) {
  VfRgba m[VF_RC_MAX_PROPS], mix = vf_rgba(0.0f, 0.0f, 0.0f, 0.0f);
  float a[VF_RC_MAX_PROPS], w[VF_RC_MAX_PROPS];
  vf_materials(p, tf, s, n, m, a);
  for (vf_int i = 0; i < n; ++i) m[i] = vf_shade(p, m[i], vf_surface_of(p, i), s->g[i], s);
  for (vf_int i = 0; i < n; ++i) a[i] = m[i].a;
  vf_decide_mpp(p, s, a, a, (const float*)m, n, w);
  for (vf_int i = 0; i < n; ++i) {
    const float wa = w[i] * m[i].a;
    mix.r += wa * m[i].r;
    mix.g += wa * m[i].g;
    mix.b += wa * m[i].b;
    mix.a += wa;
  }
  const float inv = mix.a > 0.0f ? 1.0f / mix.a : 0.0f;
  return vf_rgba(mix.r * inv, mix.g * inv, mix.b * inv, mix.a);
}

#endif
