/* Iso-surface mode of the ray caster (the first paper's Fig. 5), shared by kernels/raycast.cl
   and the scalar reference: between two consecutive samples, every visible material k whose
   probability crosses p->iso (inside: p_k >= iso, as marching cubes) contributes one surface
   point, refined by bisection on p_k along the ray and a last linear interpolation, shaded
   (Phong with material k's surface coefficients, normal from the gradient of p_k) and
   composited front to back with alpha_k. The
   crossings of one segment are composited in ray order, so several materials' surfaces
   overlap in the correct depth order. */
#ifndef VOXFUSE_ISO_H
#define VOXFUSE_ISO_H

#include "raycast_shared.h"
#include "shading.h"

/* p_k of slot k at voxel position pos. */
VF_FN float vf_iso_value(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                         long nvox, vf_int k, VfVec3 pos) {
  return vf_lerp(props + p->active[k] * nvox, vf_lerp_at(p, pos), 1, 0);
}

/* Every slot's property at l into out[0..n). */
VF_FN void vf_iso_gather(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props, VfLerp l,
                         long nvox, vf_int n, float* out) {
  for (vf_int k = 0; k < n; ++k) out[k] = vf_lerp(props + p->active[k] * nvox, l, 1, 0);
}

/* The ray parameter in [ta, tb] where p_k crosses iso, given fa = p_k(ta), fb = p_k(tb) on
   opposite sides: p->iso_steps bisections keep the bracket, then the linear zero within it. */
VF_FN float vf_iso_refine(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                          long nvox, vf_int k, VfVec3 ov, VfVec3 dv, float ta, float fa, float tb,
                          float fb) {
  const float iso = p->iso;
  const vf_int a_in = fa >= iso;
  for (vf_int s = 0; s < p->iso_steps; ++s) {
    const float tm = 0.5f * (ta + tb);
    const float fm = vf_iso_value(p, props, nvox, k, vf_add(ov, vf_scale(dv, tm)));
    if ((fm >= iso) == a_in) {
      ta = tm;
      fa = fm;
    } else {
      tb = tm;
      fb = fm;
    }
  }
  const float den = fa - fb;
  const float w = vf_fabs(den) > 1e-12f ? vf_clamp01((fa - iso) / den) : 0.5f;
  return ta + w * (tb - ta);
}

/* World-space gradient of p_k at voxel position pos: central differences of the trilinear
   field half a voxel either side, through the inverse-transpose of the affine. */
VF_FN VfVec3 vf_iso_gradient(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                             long nvox, vf_int k, VfVec3 pos) {
  const float h = 0.5f;
  const float gx = vf_iso_value(p, props, nvox, k, vf_vec3(pos.x + h, pos.y, pos.z)) -
                   vf_iso_value(p, props, nvox, k, vf_vec3(pos.x - h, pos.y, pos.z));
  const float gy = vf_iso_value(p, props, nvox, k, vf_vec3(pos.x, pos.y + h, pos.z)) -
                   vf_iso_value(p, props, nvox, k, vf_vec3(pos.x, pos.y - h, pos.z));
  const float gz = vf_iso_value(p, props, nvox, k, vf_vec3(pos.x, pos.y, pos.z + h)) -
                   vf_iso_value(p, props, nvox, k, vf_vec3(pos.x, pos.y, pos.z - h));
  return vf_xform(p->g2w, vf_vec3(gx, gy, gz), 0.0f); /* the 1/(2h) = 1 scale is irrelevant */
}

/* The surfaces between samples at ta (properties fa) and tb (fb) of the ray ov + t dv (voxel
   space, t in mm; view: unit vector toward the viewer, world), composited into acc; z gets
   the depth where acc's alpha first passes p->depth_alpha. per_slot (a build-time constant
   in the kernel): each material's own surface coefficients, else the cluster's. */
/* The lights of a crossing: point lights, attenuation and depth cueing as VfIsoLights bits
   (build-time constants in the kernel); they need the world ray o + t d and the depth per mm
   of t along the view direction. */
#define VF_ISO_POINT 1
#define VF_ISO_ATTEN 2
#define VF_ISO_CUE 4
typedef struct {
  VfVec3 o, d;        /* world ray (the voxel ray's twin: the same t) */
  float depth_per_mm; /* depth along the view direction per unit of t */
  vf_int flags;       /* VF_ISO_* */
} VfIsoLights;

/* Colour of material k's surface at ray parameter t, voxel position pos. */
VF_FN VfRgba vf_iso_shade(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                          long nvox, vf_int k, VfVec3 pos, float t, VfVec3 view, vf_int per_slot,
                          VfIsoLights lights) {
  VfRgba c = vf_rgba(p->material[k][0], p->material[k][1], p->material[k][2], p->material[k][3]);
  const float depth = t * lights.depth_per_mm;
  const vf_int lit = p->shade > 0.0f;
  const VfSurface coef = vf_slot_surface(p, per_slot && lit, k);
  const VfVec3 g = lit ? vf_iso_gradient(p, props, nvox, k, pos) : vf_vec3(0.0f, 0.0f, 0.0f);
  return vf_shade_rgba(p, lit ? VF_SHADE_PHONG : VF_SHADE_EA, lights.flags & VF_ISO_POINT,
                       lights.flags & VF_ISO_ATTEN, lights.flags & VF_ISO_CUE, c, coef, g, view,
                       vf_add(lights.o, vf_scale(lights.d, t)), depth);
}

VF_FN void vf_iso_segment(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                          long nvox, vf_int n, VfVec3 ov, VfVec3 dv, VfVec3 view, float ta,
                          const float* fa, float tb, const float* fb, vf_int per_slot,
                          VfIsoLights lights, VfRgba* acc, float* z) {
  float th[VF_RC_MAX_PROPS];
  vf_int kh[VF_RC_MAX_PROPS];
  vf_int m = 0;
  const float iso = p->iso;
  for (vf_int k = 0; k < n; ++k) {
    if ((fa[k] >= iso) == (fb[k] >= iso)) continue;
    const float t = vf_iso_refine(p, props, nvox, k, ov, dv, ta, fa[k], tb, fb[k]);
    vf_int j = m++; /* insertion in ray order; ties keep slot order */
    while (j > 0 && th[j - 1] > t) {
      th[j] = th[j - 1];
      kh[j] = kh[j - 1];
      --j;
    }
    th[j] = t;
    kh[j] = k;
  }
  for (vf_int j = 0; j < m; ++j) {
    const vf_int k = kh[j];
    const VfVec3 pos = vf_add(ov, vf_scale(dv, th[j]));
    const VfRgba c = vf_iso_shade(p, props, nvox, k, pos, th[j], view, per_slot, lights);
    vf_composite(acc, c, c.a);
    if (*z == HUGE_VALF && acc->a >= p->depth_alpha) *z = th[j];
  }
}

#endif
