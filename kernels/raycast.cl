/* Ray casting of aligned property volumes (channels or tissue probabilities): one work item
   per pixel, rays clipped to the volume box, trilinear samples every step_vox voxels,
   step-corrected opacity, front-to-back compositing and early termination.
   Build options pick the variant, so the per-sample code is straight-line:
     -D VF_NPROPS=n     property slots sampled      -D VF_NGRAD=m   gradient volumes sampled
     -D VF_FUSION=id    pipeline: a row of common/fusion_table.h (another id: #error)
     -D VF_DECISION=id  decision (VF_DECISION_*)
     -D VF_SHADING=id   shading model (VF_SHADE_*: emission + absorption, Phong, emission
                        only, hybrid)
     -D VF_POINT_LIGHTS=0|1, -D VF_ATTEN=0|1, -D VF_DEPTH_CUE=0|1   Phong's extras
     -D VF_SURFACES=0|1 Phong's coefficients per slot (p->surface), or the cluster's
     -D VF_GRAD_METHOD=id (VF_GRAD_*), -D VF_GRAD_FIELD=id (VF_GFIELD_*),
     -D VF_GRAD_OTF=0|1 gradients from the precomputed float4 volumes, or on the fly
     -D VF_IMAGES=0|1   trilinear samples from buffers, or from 3D images (the property and
                        gradient volumes as extra arguments, common/raycast_shared.h); not
                        with VF_FUSION_ISO or VF_GRAD_OTF, which read the buffers directly
     -D VF_OWN_GRIDS=0|1 the channels on one grid, or each on its own (p->own_*: the rays
                        march the reference grid; the nine methods, buffers only)
   VF_FUSION_ISO marches the same samples but composites the materials' iso-surfaces
   (common/iso.h) instead of the volume. */
#ifndef VF_SURFACES
#define VF_SURFACES 0
#endif
#ifndef VF_GRAD_METHOD
#define VF_GRAD_METHOD 0
#endif
#ifndef VF_GRAD_FIELD /* the density in the first paper's modes, else per channel */
#define VF_GRAD_FIELD (VF_FUSION <= VF_FUSION_CLASS ? VF_GFIELD_DENSITY : VF_GFIELD_CHANNELS)
#endif
#ifndef VF_GRAD_OTF
#define VF_GRAD_OTF 0
#endif
#ifndef VF_IMAGES
#define VF_IMAGES 0
#endif
/* VF_LIT, VF_NEED_POS: common/raycast_shared.h. */
#include "common/gradient.h"
#include "common/iso.h"
#include "common/occupancy.h"
#include "common/raycast_shared.h"
#include "common/shading.h"
#if !defined(VF_FUSION) || !VF_FUSION_KNOWN
#error "VF_FUSION: not the id of a row of common/fusion_table.h"
#endif
#if VF_IMAGES && (VF_FUSION == VF_FUSION_ISO || VF_GRAD_OTF)
#error "VF_IMAGES: the iso mode and gradients on the fly sample the buffers"
#endif
#if VF_OWN_GRIDS && (VF_IMAGES || VF_FUSION <= VF_FUSION_CLASS || VF_FUSION == VF_FUSION_ISO)
#error "VF_OWN_GRIDS: the nine methods over channels, sampled from buffers"
#endif

/* Variant hooks of common/fusion.h, declared here and resolved at build time below. */
VF_FN VfRgba vf_shade(__constant const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g,
                      const VfSample* s);
VF_FN vf_int vf_surfaces_on(__constant const RaycastParams* p) {
  return VF_SURFACES;
}
#if !defined(VF_DECISION) || VF_DECISION < VF_DECISION_MAX || VF_DECISION > VF_DECISION_RANGES
#error "VF_DECISION: not a decision id (common/raycast_shared.h VF_DECISION_*)"
#endif
#if VF_DECISION == VF_DECISION_EXPR && !defined(VF_EXPR_OPP) && !defined(VF_EXPR_MPP)
#error "VF_DECISION: an expression decision without its generated VF_EXPR_OPP or VF_EXPR_MPP"
#endif
/* So the last branch of each function below is the max decision (and proportional, which
   is max for OPP), or an expression of the other kind of method, whose variant never calls
   that function. */
VF_FN vf_int vf_decide_opp(__constant const RaycastParams* p, const VfSample* s, const float* x,
                           const float* a, const float* c, vf_int n);
VF_FN void vf_decide_mpp(__constant const RaycastParams* p, const VfSample* s, const float* x,
                         const float* a, const float* c, vf_int n, float* w);
#include "common/fusion.h"
#include "common/fusion_methods.h"

/* The shading of this variant (common/shading.h's vf_shade_rgba, the packet kernel's code)
   with the surface coefficients k. */
VF_FN VfRgba vf_shade(__constant const RaycastParams* p, VfRgba m, VfSurface k, VfVec3 g,
                      const VfSample* s) {
#if VF_NEED_POS
  const VfVec3 wpos = s->wpos;
  const float depth = s->depth;
#else
  const VfVec3 wpos = vf_vec3(0.0f, 0.0f, 0.0f);
  const float depth = 0.0f;
#endif
  return vf_shade_rgba(p, VF_SHADING, VF_POINT_LIGHTS, VF_ATTEN, VF_DEPTH_CUE, m, k, g, s->view,
                       wpos, depth);
}
/* f_grad of this variant: ngrad gradients, interpolated from the precomputed volumes or
   computed on the fly; the norm's one gradient serves every slot. */
VF_FN void vf_grads(__constant const RaycastParams* p, __global const float* props,
                    __global const float* grads, VfLerp l, long nvox, int ngrad,
                    VfSample* s VF_IMG_PARAMS) {
#if VF_GRAD_OTF
  vf_otf_grads(p, props, nvox, VF_GRAD_METHOD, VF_GRAD_FIELD, ngrad, s);
#else
  vf_gather_grads(p, grads, l, nvox, ngrad, s);
#endif
#if VF_GRAD_FIELD == VF_GFIELD_NORM
  vf_spread_grads(s, VF_NPROPS);
#endif
}
/* Decisions. An expression arrives as the macros VF_EXPR_OPP / VF_EXPR_MPP in source the
   host prepends (host/render/decision/decision_expr.cpp), compiled without contraction into
   fma so it does the float operations the reference does; a range table's rule and term counts
   arrive as -D VF_RANGE_RULES / VF_RANGE_TERMS, its intervals in the parameters. */
VF_FN vf_int vf_decide_opp(__constant const RaycastParams* p, const VfSample* s, const float* x,
                           const float* a, const float* c, vf_int n) {
#pragma OPENCL FP_CONTRACT OFF
#if VF_DECISION == VF_DECISION_FIXED
  return p->decision_index;
#elif VF_DECISION == VF_DECISION_EXPR && defined(VF_EXPR_OPP) /* OPP methods only */
  return vf_x_index(VF_EXPR_OPP(s->v, s->gmag, a, c), n);
#elif VF_DECISION == VF_DECISION_RANGES
  return (vf_int)
      p->range_out[vf_range_row(p, s->v, s->gmag, a, c, VF_RANGE_RULES, VF_RANGE_TERMS)][0];
#else /* max, proportional; an MPP expression's variant does not call this */
  return vf_argmax(x, n);
#endif
}
VF_FN void vf_decide_mpp(__constant const RaycastParams* p, const VfSample* s, const float* x,
                         const float* a, const float* c, vf_int n, float* w) {
#pragma OPENCL FP_CONTRACT OFF
#if VF_DECISION == VF_DECISION_FIXED
  for (vf_int i = 0; i < n; ++i) w[i] = p->weight[i];
#elif VF_DECISION == VF_DECISION_PROPORTIONAL
  vf_proportional(x, n, w);
#elif VF_DECISION == VF_DECISION_EXPR && defined(VF_EXPR_MPP) /* MPP methods only */
  VF_EXPR_MPP(s->v, s->gmag, a, c, w);
  vf_x_weights(x, n, w);
#elif VF_DECISION == VF_DECISION_RANGES
  const vf_int r = vf_range_row(p, s->v, s->gmag, a, c, VF_RANGE_RULES, VF_RANGE_TERMS);
  for (vf_int i = 0; i < n; ++i) w[i] = p->range_out[r][i];
#else /* max; an OPP expression's variant does not call this */
  vf_onehot(vf_argmax(x, n), n, w);
#endif
}

#if VF_FUSION != VF_FUSION_ISO /* the iso mode marches with vf_march_iso instead */
/* The pipeline of this variant at position l. The first paper's modes classify first and
   fetch the density gradient only for visible samples (or for Eq. 8's opacity); j is the
   class decision's material (its surface), unused by the other two. */
VF_FN VfRgba vf_sample_rgba(__constant const RaycastParams* p, __global const float* props,
                            __global const float* grads, __global const float* tf, VfLerp l,
                            long nvox, VfSample* s VF_IMG_PARAMS) {
#if VF_FUSION <= VF_FUSION_CLASS
  vf_gather_props(p, props, l, nvox, VF_NPROPS, s);
#if VF_FUSION == VF_FUSION_COMPOSED
  const vf_int j = 0;
  VfRgba m = vf_composed(p, s->v, VF_NPROPS);
#elif VF_FUSION == VF_FUSION_GRADIENT
  const vf_int j = 0;
  vf_grads(p, props, grads, l, nvox, 1, s VF_IMG_ARGS);
  VfRgba m = vf_mat_gradient(p, s, VF_NPROPS);
#elif VF_FUSION == VF_FUSION_CLASS
  vf_int j;
  VfRgba m = vf_class_decision(p, s, VF_NPROPS, &j);
#else
#error "VF_FUSION: a first-paper mode without its pipeline here"
#endif
#if VF_LIT
  if (m.a > 0.0f) {
    if (VF_FUSION != VF_FUSION_GRADIENT) vf_grads(p, props, grads, l, nvox, 1, s VF_IMG_ARGS);
    m = vf_shade(p, m, vf_material_surface(p, s, VF_NPROPS, VF_FUSION, j), s->g[0], s);
  }
#elif VF_DEPTH_CUE
  m = vf_shade(p, m, vf_cluster_surface(p), s->g[0], s);
#endif
  return m;
#else
  vf_gather_props(p, props, l, nvox, VF_NPROPS, s);
  if (vf_sample_void(s, VF_NPROPS)) return vf_rgba(0.0f, 0.0f, 0.0f, 0.0f);
  vf_grads(p, props, grads, l, nvox, VF_NGRAD, s VF_IMG_ARGS);
#if VF_FUSION == VF_FUSION_PF_OPP
  return vf_pf_opp(p, tf, s, VF_NPROPS, s->v);
#elif VF_FUSION == VF_FUSION_PF_MPP
  return vf_pf_mpp(p, tf, s, VF_NPROPS, s->v);
#elif VF_FUSION == VF_FUSION_PGF_OPP
  return vf_pf_opp(p, tf, s, VF_NPROPS, s->gmag);
#elif VF_FUSION == VF_FUSION_PGF_MPP
  return vf_pf_mpp(p, tf, s, VF_NPROPS, s->gmag);
#elif VF_FUSION == VF_FUSION_MF_OPP
  return vf_mf_opp(p, tf, s, VF_NPROPS);
#elif VF_FUSION == VF_FUSION_MF_MPP
  return vf_mf_mpp(p, tf, s, VF_NPROPS);
#elif VF_FUSION == VF_FUSION_SF_MPP
  return vf_sf_mpp(p, tf, s, VF_NPROPS);
#elif VF_FUSION == VF_FUSION_CF_OPP
  return vf_cf_opp(p, tf, s, VF_NPROPS);
#elif VF_FUSION == VF_FUSION_CF_MPP
  return vf_cf_mpp(p, tf, s, VF_NPROPS);
#else
#error "VF_FUSION: a method of common/fusion_table.h without its pipeline here"
#endif
#endif
}

#endif

/* A ray's march: its constants and the state carried from one segment to the next. */
typedef struct {
  VfVec3 o, d, ov, dv, inv_dv; /* world and voxel origin and direction */
  float t0, t1, dt, inv_dt, vox_per_mm, depth_per_mm;
} VfRay;
typedef struct {
  VfRgba acc;
  float z, prev_t;
  float occ_end; /* where the ray leaves the brick last found occupied */
  int i, last, count, started;
} VfMarch;

#if VF_FUSION != VF_FUSION_ISO /* as vf_sample_rgba */
/* Segment m->i of ray r: skip its brick if empty, else sample, composite and count it.
   Returns whether the ray goes on (segments left, not yet opaque). */
VF_FN int vf_march_step(__constant const RaycastParams* p, __global const float* props,
                        __global const float* grads, __global const float* tf,
                        __global const uchar* occ, long nvox, const VfRay* r, VfMarch* m,
                        VfSample* s VF_IMG_PARAMS) {
  const int i = m->i;
  const float ta = r->t0 + i * r->dt, tb = vf_min(ta + r->dt, r->t1), tm = 0.5f * (ta + tb);
  const VfVec3 pos = vf_add(r->ov, vf_scale(r->dv, tm));
  /* A brick is looked up once per entry: samples before the exit of the brick last found
     occupied are in it (a sample next to a face may belong to the neighbour; reading it
     costs nothing but the sample, as the reference reads every sample). */
  if (p->brick > 0 && !(tm < m->occ_end)) {
    const float exit = vf_brick_exit(p, r->ov, r->inv_dv, pos);
    if (occ[vf_brick_index(p, pos)]) {
      m->occ_end = exit;
    } else {
      /* Empty brick: resume at the first segment whose middle lies past its exit. The
         skipped samples are transparent and (class decision) have p = 0. */
      const int next = -(int)vf_floor((r->t0 - exit) * r->inv_dt + 0.5f);
      m->i = max(i, next - 1) + 1;
#if VF_FUSION == VF_FUSION_CLASS
      for (int k = 0; k < VF_NPROPS; ++k) s->prev[k] = 0.0f;
      m->prev_t = r->t0 + (m->i - 0.5f) * r->dt;
      m->started = 1;
#endif
      return m->i < m->last;
    }
  }
  const VfLerp l = vf_lerp_at(p, pos);
#if VF_GRAD_OTF || VF_OWN_GRIDS
  s->vpos = pos;
#endif
#if VF_NEED_POS
  s->wpos = vf_add(r->o, vf_scale(r->d, tm));
  s->depth = tm * r->depth_per_mm;
#endif
#if VF_FUSION == VF_FUSION_CLASS
  if (!m->started) { /* the first sample has no predecessor: f'(k) = 0 */
    vf_gather_props(p, props, l, nvox, VF_NPROPS, s);
    for (int k = 0; k < VF_NPROPS; ++k) s->prev[k] = s->v[k];
    m->prev_t = tm - r->dt;
    m->started = 1;
  }
  s->dt_vox = (tm - m->prev_t) * r->vox_per_mm;
#endif
  const VfRgba c = vf_sample_rgba(p, props, grads, tf, l, nvox, s VF_IMG_ARGS);
  vf_composite_as(VF_SHADING, &m->acc, c, (tb - ta) / p->ref_mm);
  ++m->count;
  if (m->z == HUGE_VALF && m->acc.a >= p->depth_alpha) m->z = tm;
#if VF_FUSION == VF_FUSION_CLASS
  for (int k = 0; k < VF_NPROPS; ++k) s->prev[k] = s->v[k];
  m->prev_t = tm;
#endif
  m->i = i + 1;
  return m->i < m->last && !(m->acc.a >= p->term_alpha); /* early ray termination */
}
#endif

/* Surfaces between consecutive samples (VF_FUSION_ISO). After a skip (or entering the
   occupied box) the sample before is read again, so every pair the reference sees is seen
   here. */
VF_FN void vf_march_iso(__constant const RaycastParams* p, __global const float* props,
                        __global const uchar* occ, long nvox, const VfRay* r, VfMarch* m,
                        VfSample* s) {
  const VfIsoLights lights = {r->o, r->d, r->depth_per_mm,
                              (VF_POINT_LIGHTS ? VF_ISO_POINT : 0) | (VF_ATTEN ? VF_ISO_ATTEN : 0) |
                                  (VF_DEPTH_CUE ? VF_ISO_CUE : 0)};
  for (int i = m->i; i < m->last; ++i) {
    const float ta = r->t0 + i * r->dt, tb = vf_min(ta + r->dt, r->t1), tm = 0.5f * (ta + tb);
    const VfVec3 pos = vf_add(r->ov, vf_scale(r->dv, tm));
    if (p->brick > 0 && !occ[vf_brick_index(p, pos)]) {
      const int next =
          -(int)vf_floor((r->t0 - vf_brick_exit(p, r->ov, r->inv_dv, pos)) * r->inv_dt + 0.5f);
      i = max(i, next - 1);
      m->started = 0;
      continue;
    }
    vf_iso_gather(p, props, vf_lerp_at(p, pos), nvox, VF_NPROPS, s->v);
    if (!m->started) {
      if (i == 0) { /* the ray's first sample has no predecessor */
        for (int k = 0; k < VF_NPROPS; ++k) s->prev[k] = s->v[k];
        m->prev_t = tm;
      } else {
        m->prev_t = r->t0 + (i - 0.5f) * r->dt;
        vf_iso_gather(p, props, vf_lerp_at(p, vf_add(r->ov, vf_scale(r->dv, m->prev_t))), nvox,
                      VF_NPROPS, s->prev);
      }
      m->started = 1;
    }
    vf_iso_segment(p, props, nvox, VF_NPROPS, r->ov, r->dv, s->view, m->prev_t, s->prev, tm, s->v,
                   VF_SURFACES, lights, &m->acc, &m->z);
    ++m->count;
    if (m->acc.a >= p->term_alpha) break; /* early ray termination */
    for (int k = 0; k < VF_NPROPS; ++k) s->prev[k] = s->v[k];
    m->prev_t = tm;
  }
}

/* Sets up pixel (px, py)'s ray: clipped to the volume box, segments of step_vox voxels (the
   last one shorter) sampled at their middles, the first and last that may be occupied.
   Returns whether there is a segment to march. */
VF_FN int vf_ray_setup(__constant const RaycastParams* p, int px, int py, VfRay* r, VfMarch* m,
                       VfSample* s) {
  m->acc = vf_rgba(0.0f, 0.0f, 0.0f, 0.0f);
  m->z = HUGE_VALF;
  m->occ_end = -HUGE_VALF;
  m->count = 0;
  m->i = m->last = 0;
  m->started = 0;
  vf_camera_ray(p, px, py, &r->o, &r->d);
  r->ov = vf_xform(p->w2v, r->o, 1.0f);
  r->dv = vf_xform(p->w2v, r->d, 0.0f);
  if (!vf_clip_box(p, r->ov, r->dv, &r->t0, &r->t1)) return 0;
  r->vox_per_mm = vf_length(r->dv);
  r->dt = p->step_vox / r->vox_per_mm;
  r->inv_dt = 1.0f / r->dt; /* skips: no division per brick */
  r->inv_dv = vf_inverse_dir(r->dv);
  r->depth_per_mm = vf_dot(r->d, vf_load3(p->forward));
  const int steps = (int)ceil((r->t1 - r->t0) / r->dt);
  m->last = steps;
  if (p->brick > 0 && !vf_occupied_segments(p, r->ov, r->dv, r->t0, r->dt, steps, &m->i, &m->last))
    return 0; /* the ray misses every occupied brick */
  m->prev_t = r->t0;
  s->view = vf_scale(r->d, -1.0f);
  return m->i < m->last;
}

__kernel void raycast_render(__global const float* props, /* planar property volumes */
                             __global const float* grads, /* VF_NGRAD float4 volumes */
                             __global const float* tf,    /* transfer-function tables */
                             __global const uchar* occ,   /* 1 per occupied brick */
                             __constant RaycastParams* p, __global float4* out,
                             __global float* depth, __global int* samples VF_IMG_PARAMS) {
  const int px = get_global_id(0), py = get_global_id(1);
  if (px >= p->width || py >= p->height) return;
  const long nvox = (long)p->dims[0] * p->dims[1] * p->dims[2];
  VfRay r;
  VfMarch m;
  VfSample s;
  int alive = vf_ray_setup(p, px, py, &r, &m, &s);
#if VF_FUSION == VF_FUSION_ISO
  if (alive) vf_march_iso(p, props, occ, nvox, &r, &m, &s);
#else
  while (alive) alive = vf_march_step(p, props, grads, tf, occ, nvox, &r, &m, &s VF_IMG_ARGS);
#endif
  const VfRgba f = vf_finish(p, m.acc);
  const int at = py * p->width + px;
  out[at] = (float4)(f.r, f.g, f.b, f.a);
  depth[at] = m.z;
  samples[at] = m.count;
}
