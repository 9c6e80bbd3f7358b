/* The ray-casting core shared by kernels/raycast.cl and the scalar C++ reference: the
   parameter struct (fixed-width fields, size checked on the host), small vector helpers,
   camera rays, clipping to the volume box, trilinear sampling of several volumes with one set
   of weights, step-corrected opacity and front-to-back compositing. */
#ifndef VOXFUSE_RAYCAST_SHARED_H
#define VOXFUSE_RAYCAST_SHARED_H

#include "fusion_table.h" /* the VF_FUSION_* ids */
#include "portable.h"

#define VF_RC_MAX_PROPS 8            /* property volumes a ray reads (channels or probabilities) */
#define VF_RC_MAX_LIGHTS 4           /* directional lights */
#define VF_TF_SIZE 256               /* entries of each 1D transfer-function table */
#define VF_TF_GLOBAL VF_RC_MAX_PROPS /* table slot of the study's own TF (PF-MPP, P&GF-MPP) */

/* Decision functions (-D VF_DECISION=...). */
#define VF_DECISION_MAX 0          /* OPP argmax; MPP one-hot of the argmax */
#define VF_DECISION_PROPORTIONAL 1 /* MPP w_i = x_i / sum x (OPP: as max) */
#define VF_DECISION_FIXED 2        /* OPP a fixed index; MPP fixed weights */
/* Shading models (-D VF_SHADING=...): 0 and 1 keep their old meaning. */
#define VF_SHADE_EA 0       /* emission + absorption: the material's colour, unlit */
#define VF_SHADE_PHONG 1    /* surface: Phong with the lights */
#define VF_SHADE_EMISSION 2 /* emission only: additive, nothing absorbed */
#define VF_SHADE_HYBRID 3   /* surface + volume: Phong where |g| is large, emission inside */
/* A ray caster's shading options: -D VF_SHADING=id and Phong's extras -D VF_POINT_LIGHTS=0|1,
   -D VF_ATTEN=0|1, -D VF_DEPTH_CUE=0|1. Lit models read gradients; the sample's world
   position and depth serve point lights, attenuation and depth cueing. */
#ifdef VF_SHADING
#ifndef VF_POINT_LIGHTS
#define VF_POINT_LIGHTS 0
#endif
#ifndef VF_ATTEN
#define VF_ATTEN 0
#endif
#ifndef VF_DEPTH_CUE
#define VF_DEPTH_CUE 0
#endif
#define VF_LIT (VF_SHADING == VF_SHADE_PHONG || VF_SHADING == VF_SHADE_HYBRID)
#define VF_NEED_POS (VF_POINT_LIGHTS || VF_ATTEN || VF_DEPTH_CUE)
#define VF_SHADES (VF_LIT || VF_DEPTH_CUE) /* the sample's colour changes */
#endif
/* Gradient methods (-D VF_GRAD_METHOD=...) and the fields they differentiate
   (-D VF_GRAD_FIELD=...). */
#define VF_GRAD_SOBEL 0
#define VF_GRAD_CENTRAL 1
#define VF_GRAD_FORWARD 2
#define VF_GRAD_BACKWARD 3
#define VF_GFIELD_CHANNELS 0  /* one gradient per slot (per component) */
#define VF_GFIELD_DENSITY 1   /* D = sum alpha_k p_k (material modes) */
#define VF_GFIELD_NORM 2      /* |v| = sqrt(sum v_k^2) over the slots, shared by every slot */
#define VF_DECISION_EXPR 3    /* a user expression compiled in (VF_EXPR_OPP / VF_EXPR_MPP) */
#define VF_DECISION_RANGES 4  /* range table in range_* (-D VF_RANGE_RULES, VF_RANGE_TERMS) */
#define VF_RANGE_MAX_RULES 16 /* rules of a range table */
#define VF_RANGE_MAX_TERMS 8  /* intervals per rule */

typedef struct {
  float w2v[12];    /* world (mm) -> voxel index, 3x4 row-major (inverse of the affine) */
  float g2w[12];    /* voxel-index gradient -> world gradient: inverse transpose, 3x3 in 3x4 */
  float eye[4];     /* camera position (perspective) or image-plane centre (orthographic) */
  float forward[4]; /* unit view direction */
  float right[4];   /* half the image plane's width: tan(fov/2)*aspect, or mm (ortho) */
  float up[4];      /* half the image plane's height */
  vf_int dims[4];   /* nx, ny, nz, voxels per volume is nx*ny*nz */
  vf_int width, height, ortho, props;              /* image, camera kind, active property volumes */
  vf_int lights, decision_index, fusion, decision; /* fusion/decision: reference only */
  vf_int brick, bdims[3];     /* empty-space skipping: brick edge in voxels (0: off), bricks */
  float occ_lo[4], occ_hi[4]; /* voxel-space box around the occupied bricks */
  float step_vox;             /* sample spacing along the ray in voxel units */
  float ref_mm;      /* opacity reference length: alpha is the opacity of ref_mm of material */
  float term_alpha;  /* early termination once accumulated alpha reaches this (>1: never) */
  float depth_alpha; /* depth is written at the first sample where alpha passes this */
  float gmin, gmax;  /* global |G| range of the density volume (Eq. 9) */
  float class_slope; /* dp/dt (per voxel) that makes a class-decision sample fully opaque */
  float shade;       /* 1: Phong shading, 0: emission + absorption only */
  float ka, kd, ks, shininess;
  float background[4];                    /* straight rgb + alpha behind the volume */
  vf_int active[VF_RC_MAX_PROPS];         /* the property volume each slot reads */
  float material[VF_RC_MAX_PROPS][4];     /* C_k rgb and alpha_k per slot */
  float weight[VF_RC_MAX_PROPS];          /* fixed MPP weights per slot (sum 1) */
  float tf_range[VF_RC_MAX_PROPS + 1][2]; /* value at table entry 0, entries per unit value */
  float light_dir[VF_RC_MAX_LIGHTS][4];   /* unit vector toward each light, world */
  float light_col[VF_RC_MAX_LIGHTS][4];   /* its rgb intensity */
  float iso;                              /* iso mode: the surface value of every p_k */
  vf_int iso_steps;                       /* iso mode: bisection steps per crossing */
  vf_int grad_method;                     /* VF_GRAD_* */
  vf_int grad_field;                      /* VF_GFIELD_* */
  vf_int grad_otf;                        /* 1: gradients on the fly (reference only) */
  vf_int shade_model;                     /* VF_SHADE_* (reference only) */
  vf_int point_lights;                    /* some light_dir[l][3] is 1 (a position) */
  vf_int attenuate, depth_cueing;         /* light attenuation, depth cueing on */
  vf_int surfaces;                        /* 1: per-slot surfaces (reference only) */
  float atten[4];                         /* a, b, c of att(d) = 1 / (a + b d + c d^2) */
  float cue[4];                           /* depth cueing: near depth, 1 / (far - near), strength */
  float hybrid_inv_g;                     /* hybrid: 1 / the |g| at which a sample is all surface */
  float shade_pad2[3];
  /* Range-table decision (common/decision.h): rule r holds range_terms closed intervals
     [range_lo, range_hi] on inputs range_in (kind * VF_RC_MAX_PROPS + slot); row r of
     range_out is its result (OPP: [0] the 0-based index; MPP: the weights), row
     range_rules the default. */
  vf_int range_rules, range_terms, range_pad[2];
  vf_int range_in[VF_RANGE_MAX_RULES][VF_RANGE_MAX_TERMS];
  float range_lo[VF_RANGE_MAX_RULES][VF_RANGE_MAX_TERMS];
  float range_hi[VF_RANGE_MAX_RULES][VF_RANGE_MAX_TERMS];
  float range_out[VF_RANGE_MAX_RULES + 1][VF_RC_MAX_PROPS];
  /* Surface coefficients per slot: ka, kd, ks, shininess (the cluster's ka.. when the
     settings give none); read only by variants with -D VF_SURFACES=1. */
  float surface[VF_RC_MAX_PROPS][4];
  /* Volumes on their own grids (kernels: -D VF_OWN_GRIDS=1; the reference: own_grids = 1).
     The ray marches the reference grid above (dims, w2v, g2w, bricks); slot k's property
     volume lies on its own grid of own_dims[k] voxels at float offset own_at[k] of the
     property buffer, its gradient volume at float4 offset own_gat[k] of the gradient buffer
     (world units, computed on that grid), and a sample at reference voxel position pos reads
     both trilinearly at own_r2o[k] pos (reference voxel -> own voxel, 3x4), 0 outside the
     own voxel box (as resampling writes there). own_dims[k][3]: 0, test the box; 1, the whole
     reference box lies inside slot k's (no test); 2, slot k lies on the reference grid
     itself (the reference's corners serve it). */
  vf_int own_grids, own_pad[3];
  vf_int own_dims[VF_RC_MAX_PROPS][4];
  vf_int own_at[VF_RC_MAX_PROPS];
  vf_int own_gat[VF_RC_MAX_PROPS];
  float own_r2o[VF_RC_MAX_PROPS][12];
} RaycastParams;

/* Whether slots read their own grids: a build option in the kernels, a field in the
   reference. */
#ifdef __OPENCL_VERSION__
#ifndef VF_OWN_GRIDS
#define VF_OWN_GRIDS 0
#endif
#define VF_OWN(p) VF_OWN_GRIDS
#else
#define VF_OWN(p) ((p)->own_grids)
#endif

/* --- 3-vectors and colours usable from both compilers --- */
typedef struct {
  float x, y, z;
} VfVec3;
typedef struct {
  float r, g, b, a;
} VfRgba;

VF_FN VfVec3 vf_vec3(float x, float y, float z) {
  VfVec3 v;
  v.x = x;
  v.y = y;
  v.z = z;
  return v;
}
VF_FN VfRgba vf_rgba(float r, float g, float b, float a) {
  VfRgba c;
  c.r = r;
  c.g = g;
  c.b = b;
  c.a = a;
  return c;
}
VF_FN VfVec3 vf_add(VfVec3 a, VfVec3 b) {
  return vf_vec3(a.x + b.x, a.y + b.y, a.z + b.z);
}
VF_FN VfVec3 vf_scale(VfVec3 a, float s) {
  return vf_vec3(a.x * s, a.y * s, a.z * s);
}
VF_FN float vf_dot(VfVec3 a, VfVec3 b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
VF_FN float vf_length(VfVec3 a) {
  return vf_sqrt(vf_dot(a, a));
}
VF_FN VfVec3 vf_load3(VF_CONSTANT const float* v) {
  return vf_vec3(v[0], v[1], v[2]);
}
/* Rows 0..2 of a 3x4 matrix times (v, w): w = 1 for points, 0 for directions. */
VF_FN VfVec3 vf_xform(VF_CONSTANT const float* m, VfVec3 v, float w) {
  return vf_vec3(m[0] * v.x + m[1] * v.y + m[2] * v.z + m[3] * w,
                 m[4] * v.x + m[5] * v.y + m[6] * v.z + m[7] * w,
                 m[8] * v.x + m[9] * v.y + m[10] * v.z + m[11] * w);
}

/* --- Camera: the world-space ray through the centre of pixel (px, py), row 0 on top ---
   Perspective rays leave the eye; orthographic rays leave the image plane, all parallel.
   The direction is a unit vector, so the ray parameter t is in mm. */
VF_FN void vf_camera_ray(VF_CONSTANT const RaycastParams* p, vf_int px, vf_int py, VfVec3* origin,
                         VfVec3* dir) {
  const float u = 2.0f * ((float)px + 0.5f) / (float)p->width - 1.0f;
  const float v = 1.0f - 2.0f * ((float)py + 0.5f) / (float)p->height;
  const VfVec3 offset = vf_add(vf_scale(vf_load3(p->right), u), vf_scale(vf_load3(p->up), v));
  const VfVec3 f = vf_load3(p->forward);
  const float ortho = (float)p->ortho;
  *origin = vf_add(vf_load3(p->eye), vf_scale(offset, ortho));
  const VfVec3 d = vf_add(f, vf_scale(offset, 1.0f - ortho));
  *dir = vf_scale(d, 1.0f / vf_length(d));
}

/* --- Clipping (vf_clip_range: common/lane_ops.h). */
/* The box of voxel centres +-0.5. */
VF_FN vf_int vf_clip_box(VF_CONSTANT const RaycastParams* p, VfVec3 o, VfVec3 d, float* t0,
                         float* t1) {
  const float lo[3] = {-0.5f, -0.5f, -0.5f};
  const float hi[3] = {(float)p->dims[0] - 0.5f, (float)p->dims[1] - 0.5f,
                       (float)p->dims[2] - 0.5f};
  return vf_clip_range(lo, hi, o.x, o.y, o.z, d.x, d.y, d.z, t0, t1);
}

/* --- Trilinear sampling: the 8 corner offsets and weights at a voxel position, computed
   once and applied to every volume (same layout, x fastest, clamped to the edge voxels). */
typedef struct {
  long i000, dx, dy, dz; /* index of the lower corner and the steps to the upper ones */
  float fx, fy, fz;
#if defined(__OPENCL_VERSION__) && VF_IMAGES
  float4 at; /* the clamped position + 0.5: the voxel-centre image coordinate */
#endif
} VfLerp;

VF_FN VfLerp vf_lerp_dims(VF_CONSTANT const vf_int* dims, VfVec3 pos) {
  const float mx = (float)(dims[0] - 1), my = (float)(dims[1] - 1), mz = (float)(dims[2] - 1);
  const float x = vf_min(vf_max(pos.x, 0.0f), mx), y = vf_min(vf_max(pos.y, 0.0f), my),
              z = vf_min(vf_max(pos.z, 0.0f), mz);
  /* x, y, z >= 0 here, so truncation is their floor. */
  const vf_int x0 = (vf_int)vf_min(x, vf_max(mx - 1.0f, 0.0f));
  const vf_int y0 = (vf_int)vf_min(y, vf_max(my - 1.0f, 0.0f));
  const vf_int z0 = (vf_int)vf_min(z, vf_max(mz - 1.0f, 0.0f));
  VfLerp l;
  const long sy = (long)dims[0], sz = (long)dims[0] * (long)dims[1];
  l.i000 = x0 + y0 * sy + z0 * sz;
  l.dx = dims[0] > 1 ? 1 : 0; /* a one-voxel axis has no upper neighbour */
  l.dy = dims[1] > 1 ? sy : 0;
  l.dz = dims[2] > 1 ? sz : 0;
  l.fx = x - (float)x0;
  l.fy = y - (float)y0;
  l.fz = z - (float)z0;
#if defined(__OPENCL_VERSION__) && VF_IMAGES
  l.at = (float4)(x + 0.5f, y + 0.5f, z + 0.5f, 0.0f);
#endif
  return l;
}
VF_FN VfLerp vf_lerp_at(VF_CONSTANT const RaycastParams* p, VfVec3 pos) {
  return vf_lerp_dims(p->dims, pos);
}

/* Slot k on its own grid at reference voxel position pos: the corners and weights there, and
   whether pos lies in the own voxel box (within half a voxel of the outer centres). */
VF_FN VfLerp vf_own_lerp_at(VF_CONSTANT const RaycastParams* p, vf_int k, VfVec3 pos,
                            vf_int* inside) {
  const VfVec3 q = vf_xform(p->own_r2o[k], pos, 1.0f);
  VF_CONSTANT const vf_int* n = p->own_dims[k];
  *inside = q.x >= -0.5f && q.x <= (float)n[0] - 0.5f && q.y >= -0.5f &&
            q.y <= (float)n[1] - 0.5f && q.z >= -0.5f && q.z <= (float)n[2] - 0.5f;
  return vf_lerp_dims(n, q);
}

/* Component c of a volume with `stride` floats per voxel (1: scalar, 4: float4 gradients). */
VF_FN float vf_lerp(const VF_GLOBAL float* vol, VfLerp l, vf_int stride, vf_int c) {
  const VF_GLOBAL float* b = vol + l.i000 * stride + c;
  const long X = l.dx * stride, Y = l.dy * stride, Z = l.dz * stride;
  const float c00 = b[0] + l.fx * (b[X] - b[0]);
  const float c10 = b[Y] + l.fx * (b[Y + X] - b[Y]);
  const float c01 = b[Z] + l.fx * (b[Z + X] - b[Z]);
  const float c11 = b[Z + Y] + l.fx * (b[Z + Y + X] - b[Z + Y]);
  const float c0 = c00 + l.fy * (c10 - c00), c1 = c01 + l.fy * (c11 - c01);
  return c0 + l.fz * (c1 - c0);
}

/* All four components of a volume of float4 (x fastest): in the kernel eight vector loads and
   seven vector blends, the same arithmetic as four vf_lerp calls of stride 4. */
#ifdef __OPENCL_VERSION__
VF_FN float4 vf_lerp4(const __global float4* vol, VfLerp l) {
  const __global float4* b = vol + l.i000;
  const float4 c00 = mix(b[0], b[l.dx], l.fx), c10 = mix(b[l.dy], b[l.dy + l.dx], l.fx);
  const float4 c01 = mix(b[l.dz], b[l.dz + l.dx], l.fx);
  const float4 c11 = mix(b[l.dz + l.dy], b[l.dz + l.dy + l.dx], l.fx);
  return mix(mix(c00, c10, l.fy), mix(c01, c11, l.fy), l.fz);
}
#endif

/* --- The per-sample queries (the second paper's f_prop and f_grad) --- */
typedef struct {
  float v[VF_RC_MAX_PROPS];    /* property per slot */
  float prev[VF_RC_MAX_PROPS]; /* the previous sample's properties (class decision) */
  VfVec3 g[VF_RC_MAX_PROPS];   /* gradient per gradient volume, world units */
  float gmag[VF_RC_MAX_PROPS]; /* |g| interpolated from the precomputed magnitudes */
  VfVec3 view;                 /* unit vector toward the viewer */
  float dt_vox;                /* voxel distance from the previous sample */
  VfVec3 vpos;                 /* voxel position (gradients on the fly) */
  VfVec3 wpos;                 /* world position, mm (point lights) */
  float depth;                 /* mm along the view direction (depth cueing, attenuation) */
  /* own grids: each slot's corners at vpos and whether vpos lies in its box, from
     vf_gather_props for the gradients of the same sample */
  VfLerp own_l[VF_RC_MAX_PROPS];
  vf_int own_in[VF_RC_MAX_PROPS];
} VfSample;

/* Whether one of the n sampled channel values is NaN: its trilinear cell touches a voxel
   that was NaN or inf in the input, and the sample is empty space (the host uploads such
   voxels as NaN; probability volumes as 0). */
VF_FN vf_int vf_sample_void(const VfSample* s, vf_int n) {
  vf_int any = 0;
  for (vf_int k = 0; k < n; ++k) any |= vf_isnan(s->v[k]) ? 1 : 0;
  return any;
}

/* Slot k's property on its own grid at reference voxel position pos (0 outside it). */
VF_FN float vf_own_value(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props, vf_int k,
                         VfVec3 pos) {
  vf_int inside;
  const VfLerp l = vf_own_lerp_at(p, k, pos, &inside);
  return inside ? vf_lerp(props + p->own_at[k], l, 1, 0) : 0.0f;
}

/* Samples n property slots (planar volumes of nvox voxels) at l; on their own grids, each at
   the sample's voxel position s->vpos. */
VF_FN void vf_gather_props(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                           VfLerp l, long nvox, vf_int n, VfSample* s) {
  if (VF_OWN(p)) {
    for (vf_int k = 0; k < n; ++k) {
      if (p->own_dims[k][3] == 2) /* on the reference grid itself: l */
        s->own_l[k] = l, s->own_in[k] = 1;
      else
        s->own_l[k] = vf_own_lerp_at(p, k, s->vpos, &s->own_in[k]);
      s->v[k] = s->own_in[k] ? vf_lerp(props + p->own_at[k], s->own_l[k], 1, 0) : 0.0f;
    }
    return;
  }
  for (vf_int k = 0; k < n; ++k) s->v[k] = vf_lerp(props + p->active[k] * nvox, l, 1, 0);
}
/* One float4 gradient volume (gx, gy, gz, |G|) at l into slot k of s. */
VF_FN void vf_gather_grad(const VF_GLOBAL float* g, VfLerp l, vf_int k, VfSample* s) {
#ifdef __OPENCL_VERSION__
  const float4 v = vf_lerp4((const __global float4*)g, l);
  s->g[k] = vf_vec3(v.x, v.y, v.z);
  s->gmag[k] = v.w;
#else
  s->g[k] = vf_vec3(vf_lerp(g, l, 4, 0), vf_lerp(g, l, 4, 1), vf_lerp(g, l, 4, 2));
  s->gmag[k] = vf_lerp(g, l, 4, 3);
#endif
}
/* Samples ngrad gradient volumes at l; on their own grids, each at the corners
   vf_gather_props found for this sample (0 outside). */
VF_FN void vf_gather_grads(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* grads,
                           VfLerp l, long nvox, vf_int ngrad, VfSample* s) {
  for (vf_int k = 0; k < ngrad; ++k) {
    if (VF_OWN(p)) {
      vf_gather_grad(grads + (long)p->own_gat[k] * 4, s->own_l[k], k, s);
      if (!s->own_in[k]) s->g[k] = vf_vec3(0.0f, 0.0f, 0.0f), s->gmag[k] = 0.0f;
    } else {
      vf_gather_grad(grads + k * nvox * 4, l, k, s);
    }
  }
}
/* Both: the second paper's f_prop and f_grad at one sample. */
VF_FN void vf_gather(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                     const VF_GLOBAL float* grads, VfLerp l, long nvox, vf_int n, vf_int ngrad,
                     VfSample* s) {
  vf_gather_props(p, props, l, nvox, n, s);
  vf_gather_grads(p, grads, l, nvox, ngrad, s);
}

#if defined(__OPENCL_VERSION__) && VF_IMAGES
/* The image variant (-D VF_IMAGES=1): slot k's property volume is the image pk, gradient
   volume k the CL_RGBA image gk, read with the filtering hardware at the clamped position +
   0.5 (texel centres), which selects the same corners and weights as vf_lerp_at (up to the
   device's filter precision). The images travel as separate arguments (OpenCL C has no
   arrays of images): VF_IMG_PARAMS declares them, VF_IMG_ARGS passes them on. */
#define VF_IMG_PARAMS                                                         \
  , read_only image3d_t p0, read_only image3d_t p1, read_only image3d_t p2,   \
      read_only image3d_t p3, read_only image3d_t p4, read_only image3d_t p5, \
      read_only image3d_t p6, read_only image3d_t p7, read_only image3d_t g0, \
      read_only image3d_t g1, read_only image3d_t g2, read_only image3d_t g3, \
      read_only image3d_t g4, read_only image3d_t g5, read_only image3d_t g6, \
      read_only image3d_t g7
#define VF_IMG_ARGS , p0, p1, p2, p3, p4, p5, p6, p7, g0, g1, g2, g3, g4, g5, g6, g7
__constant sampler_t vf_img_smp =
    CLK_NORMALIZED_COORDS_FALSE | CLK_ADDRESS_CLAMP_TO_EDGE | CLK_FILTER_LINEAR;
VF_FN void vf_img_gather_props(VfLerp l, vf_int n, VfSample* s VF_IMG_PARAMS) {
#define VF_IMG_PROP(k, img) \
  if (k < n) s->v[k] = read_imagef(img, vf_img_smp, l.at).x
  VF_IMG_PROP(0, p0);
  VF_IMG_PROP(1, p1);
  VF_IMG_PROP(2, p2);
  VF_IMG_PROP(3, p3);
  VF_IMG_PROP(4, p4);
  VF_IMG_PROP(5, p5);
  VF_IMG_PROP(6, p6);
  VF_IMG_PROP(7, p7);
#undef VF_IMG_PROP
}
VF_FN void vf_img_gather_grads(VfLerp l, vf_int ngrad, VfSample* s VF_IMG_PARAMS) {
#define VF_IMG_GRAD(k, img)                              \
  if (k < ngrad) {                                       \
    const float4 v = read_imagef(img, vf_img_smp, l.at); \
    s->g[k] = vf_vec3(v.x, v.y, v.z);                    \
    s->gmag[k] = v.w;                                    \
  }                                                      \
  (void)0
  VF_IMG_GRAD(0, g0);
  VF_IMG_GRAD(1, g1);
  VF_IMG_GRAD(2, g2);
  VF_IMG_GRAD(3, g3);
  VF_IMG_GRAD(4, g4);
  VF_IMG_GRAD(5, g5);
  VF_IMG_GRAD(6, g6);
  VF_IMG_GRAD(7, g7);
#undef VF_IMG_GRAD
}
/* From here on the kernel's calls read the images; the buffer arguments stay in the calls
   (unused), so raycast.cl's pipeline is the same text in both variants. */
#define vf_gather_props(p, props, l, nvox, n, s) vf_img_gather_props(l, n, s VF_IMG_ARGS)
#define vf_gather_grads(p, grads, l, nvox, ngrad, s) vf_img_gather_grads(l, ngrad, s VF_IMG_ARGS)
#else
#define VF_IMG_PARAMS
#define VF_IMG_ARGS
#endif

/* --- Compositing --- */
/* The step correction of an opacity: vf_correct_alpha (common/lane_ops.h). */

/* Front to back: C += (1 - A) a C_s, A += (1 - A) a, with C premultiplied. */
VF_FN void vf_composite(VfRgba* acc, VfRgba s, float alpha) {
  vf_accumulate(0, 1, s.r, s.g, s.b, s.a, alpha, 0.0f, &acc->r, &acc->g, &acc->b, &acc->a);
}
/* The sample s of a segment of length_ratio reference lengths, by shading model `model`
   (VF_SHADE_EMISSION: additive, vf_accumulate; else front to back with the corrected
   opacity). */
VF_FN void vf_composite_as(vf_int model, VfRgba* acc, VfRgba s, float length_ratio) {
  vf_accumulate(model == VF_SHADE_EMISSION, 1, s.r, s.g, s.b, s.a,
                vf_correct_alpha(s.a, length_ratio), length_ratio, &acc->r, &acc->g, &acc->b,
                &acc->a);
}

/* The ray's premultiplied colour over the background, returned straight (not premultiplied)
   as the image files store it; never NaN. */
VF_FN VfRgba vf_finish(VF_CONSTANT const RaycastParams* p, VfRgba acc) {
  const float ba = p->background[3], rest = 1.0f - acc.a;
  const float a = acc.a + rest * ba;
  const float inv = a > 0.0f ? 1.0f / a : 0.0f;
  return vf_rgba(vf_clamp01((acc.r + rest * ba * p->background[0]) * inv),
                 vf_clamp01((acc.g + rest * ba * p->background[1]) * inv),
                 vf_clamp01((acc.b + rest * ba * p->background[2]) * inv), vf_clamp01(a));
}

#endif
