/* Ray packets for CPU devices: one work item marches a tile of VF_PACKET rays (4x4 or 4x2
   pixels) together, every per-sample operation on a float16 / float8 of rays, so the SIMD
   units take VF_PACKET rays per instruction. PoCL runs kernels/raycast.cl's one ray per work
   item as scalar code (it cannot vectorise a divergent ray loop across work items); a GPU
   runs that kernel, and so does every pipeline this one does not serve.
   It serves channels through their 1D transfer functions under the max OPP decision, a
   fixed slot, an expression or a range table (PF-OPP and MF-OPP with a gradient per channel;
   CF-OPP, which is MF-OPP with the chosen slot's surface), the MPP methods PF-MPP, P&GF-MPP,
   MF-MPP, SF-MPP and CF-MPP under the max, proportional, fixed or a user's decision and
   P&GF-OPP under max, a fixed slot or a user's decision (common/packet_mix.h; rules that
   read colours under -D VF_DECISION_COLOURS=1: the materials', in MF and SF, CF-MPP's
   shaded ones; CF-OPP's stay on one ray), the norm's gradient too: the
   single-volume scene of a plain `voxfuse render t1.nii.gz` and of VTK's comparison; and the
   first paper's three material modes and its iso-surfaces (VF_FUSION_ISO: the packets find
   the crossings, common/iso.h refines and shades each lane's) over the visible materials'
   probabilities; each under
   every shading model, point lights, attenuation and depth cueing with the cluster's
   coefficients or, under -D VF_SURFACES=1, the slots' (SF-MPP, CF-MPP: slot k's for channel
   k; the others per lane: the chosen slot's or material's, or the weights' mix), precomputed
   gradients or, under -D VF_GRAD_OTF=1, gradients on the fly (common/gradient.h, each
   visible lane's in turn), buffers (host/render/raycast/raycast_packet.cpp).
   Per lane it takes raycast_render's segments, brick skips, opacity correction and early
   termination with the same operations, fused where raycast_render's are and not where they
   are not (the tests check equal sample counts and depths; unshaded SRI24 T1 images are
   identical). Shading is the one-ray kernel's code (common/phong_ops.h); lit images
   differ by the rounding of the gradient blends, taken in another order. Lanes whose ray
   has ended ride along masked.
     -D VF_PACKET=16|8   rays per work item
     -D VF_SHADING=id    VF_SHADE_*, with -D VF_POINT_LIGHTS, VF_ATTEN, VF_DEPTH_CUE=0|1
     -D VF_FUSION=id     VF_FUSION_PF_OPP or VF_FUSION_MF_OPP: the channels' tables (max,
                         proportional, fixed or range-table decision);
                         VF_FUSION_PF_MPP, _PGF_MPP, _PGF_OPP, _MF_MPP, _SF_MPP or
                         _CF_MPP with -D VF_DECISION=id (max, proportional, fixed, ranges):
                         their mixes; a range table with -D VF_RANGE_RULES, VF_RANGE_TERMS;
                         VF_FUSION_COMPOSED (Eq. 7), VF_FUSION_GRADIENT (Eqs. 8-9) or
                         VF_FUSION_CLASS (Eq. 6) over the materials, lit by the density's
                         gradient; VF_FUSION_ISO their iso-surfaces
     -D VF_NPROPS=n      slots sampled
     -D VF_GRAD_NORM=1   the norm's one gradient for every slot (one grid)
     -D VF_VOIDS=1       channels holding NaN (non-finite input voxels): a sample touching
                         one is transparent, as raycast_render's vf_sample_void
     -D VF_OWN_GRIDS=0|1 the channels on one grid, or each on its own (p->own_*), as
                         raycast_render's */
#ifndef VF_PACKET
#define VF_PACKET 16
#endif
/* On a CPU without AVX-512, PoCL's clang warns (-Wpsabi) at every call that passes a float16
   or int16 by value, ours and the built-ins' (select, convert_float16, ...) alike: there such
   vectors travel in memory instead of 512-bit registers. Every function of the program, PoCL's
   built-in library included, is compiled for that one target and the helpers are inlined, so
   no call can cross the two conventions; the 16-ray packet cannot do without float16 calls.
   The warning says nothing about this code: silence it, and only it. */
#ifdef __has_warning
#if __has_warning("-Wpsabi")
#pragma clang diagnostic ignored "-Wpsabi"
#endif
#endif
#ifndef VF_NPROPS
#define VF_NPROPS 1
#endif
#ifndef VF_GRAD_NORM
#define VF_GRAD_NORM 0
#endif
#ifndef VF_VOIDS
#define VF_VOIDS 0
#endif
#ifndef VF_GRAD_OTF
#define VF_GRAD_OTF 0
#endif
#ifndef VF_DECISION_COLOURS /* a range table or expression reads the materials' colours */
#define VF_DECISION_COLOURS 0
#endif
#ifndef VF_GRAD_METHOD
#define VF_GRAD_METHOD 0
#endif
/* An emitted decision expression (prepended by the host) calls these lanes' helpers. */
#define VF_X(name) vfp_x_##name
#define VF_XF(x) ((vfloat)(x))
#include "common/occupancy.h"
#include "common/raycast_shared.h"
#ifndef VF_GRAD_FIELD /* on the fly: the density in the first paper's modes, else per channel */
#define VF_GRAD_FIELD                                 \
  (VF_GRAD_NORM                   ? VF_GFIELD_NORM    \
   : VF_FUSION <= VF_FUSION_CLASS ? VF_GFIELD_DENSITY \
                                  : VF_GFIELD_CHANNELS)
#endif
#if VF_GRAD_OTF
#include "common/gradient.h"
#endif
/* The pipelines served (host/render/raycast/raycast_packet.cpp picks them); any other id is an
   error, not a silent PF-OPP. */
#if !defined(VF_FUSION) || !(VF_FUSION == VF_FUSION_COMPOSED || VF_FUSION == VF_FUSION_GRADIENT || \
                             VF_FUSION == VF_FUSION_CLASS || VF_FUSION == VF_FUSION_PF_OPP ||      \
                             VF_FUSION == VF_FUSION_MF_OPP || VF_FUSION == VF_FUSION_PF_MPP ||     \
                             VF_FUSION == VF_FUSION_MF_MPP || VF_FUSION == VF_FUSION_SF_MPP ||     \
                             VF_FUSION == VF_FUSION_CF_MPP || VF_FUSION == VF_FUSION_PGF_OPP ||    \
                             VF_FUSION == VF_FUSION_PGF_MPP || VF_FUSION == VF_FUSION_ISO)
#error "VF_FUSION: the packet kernel serves the material modes, iso and the channel methods"
#endif
#if defined(VF_DECISION) && (VF_DECISION < VF_DECISION_MAX || VF_DECISION > VF_DECISION_RANGES)
#error "VF_DECISION: not a decision id (common/raycast_shared.h VF_DECISION_*)"
#endif
#if defined(VF_DECISION) && VF_DECISION == VF_DECISION_EXPR && !defined(VF_EXPR_OPP) && \
    !defined(VF_EXPR_MPP)
#error "VF_DECISION: an expression decision without its generated VF_EXPR_OPP or VF_EXPR_MPP"
#endif
#define VF_MATERIALS (VF_FUSION <= VF_FUSION_CLASS) /* the first paper's modes */
#define VF_ISO (VF_FUSION == VF_FUSION_ISO)
#if VF_OWN_GRIDS && (VF_MATERIALS || VF_ISO)
#error "VF_OWN_GRIDS: the channel methods only (the probabilities lie on one grid)"
#endif

#include "common/lanes.h"

/* --- Gathers: per lane at that lane's index. LLVM turns a vector built from loads into
   vgatherdps, which was slower here than loads of pairs into private memory and shuffles. */
typedef union {
  float2 lane[VF_PACKET];
  float16 row[VF_PACKET / 8];
} VfLanes2;
/* Each lane's pair b[i], b[i + 1] (lo, hi). vload2 needs only the floats' alignment. */
VF_FN void vfp_gather2(const __global float* b, vint i, vfloat* lo, vfloat* hi) {
  VfLanes2 u;
#define VF_LD(k, c) u.lane[k] = vload2(0, b + i.c)
  VF_LD(0, s0);
  VF_LD(1, s1);
  VF_LD(2, s2);
  VF_LD(3, s3);
  VF_LD(4, s4);
  VF_LD(5, s5);
  VF_LD(6, s6);
  VF_LD(7, s7);
#if VF_PACKET == 16
  VF_LD(8, s8);
  VF_LD(9, s9);
  VF_LD(10, sa);
  VF_LD(11, sb);
  VF_LD(12, sc);
  VF_LD(13, sd);
  VF_LD(14, se);
  VF_LD(15, sf);
  *lo = (vfloat)(u.row[0].even, u.row[1].even);
  *hi = (vfloat)(u.row[0].odd, u.row[1].odd);
#else
  *lo = u.row[0].even;
  *hi = u.row[0].odd;
#endif
#undef VF_LD
}
VF_FN vint vfp_gather_occ(const __global uchar* b, vint i) {
#define VF_LD(k) (int)b[k]
  return (vint)(VF_LANES(VF_LD, i));
#undef VF_LD
}

/* --- Empty-space skipping (occupancy.h) lane-wise --- */
VF_FN vint vfp_brick_index(__constant const RaycastParams* p, vfloat x, vfloat y, vfloat z) {
  const float ib = 1.0f / (float)p->brick;
  const vint bx = clamp(vf_cvt_i(vfp_floor(x * ib)), 0, p->bdims[0] - 1);
  const vint by = clamp(vf_cvt_i(vfp_floor(y * ib)), 0, p->bdims[1] - 1);
  const vint bz = clamp(vf_cvt_i(vfp_floor(z * ib)), 0, p->bdims[2] - 1);
  return bx + p->bdims[0] * (by + p->bdims[1] * bz);
}
/* One axis of vf_brick_exit: t where the ray leaves the brick slab along it (no limit on an
   axis the ray runs parallel to, inv = 0). */
VF_FN vfloat vfp_slab_exit(float b, float ib, vfloat pos, vfloat o, vfloat inv) {
  const vfloat lo = vfp_floor(pos * ib) * b;
  const vfloat edge = select(lo, lo + b, inv > 0.0f);
  return select((edge - o) * inv, (vfloat)3.0e38f, inv == 0.0f);
}

/* The shading functions (vfp_shade_sample, VfpView, VfpPlace) and the range table's rule
   (vfp_range_row): the one-ray kernel's code. */
/* The lane macros, the code over them, their end: in this order. */
/* clang-format off */
#include "common/lane_packet.h"
#include "common/phong_ops.h"
#include "common/decision_lanes.h"
#include "common/material_ops.h"
#include "common/lane_end.h"
/* clang-format on */

#include "common/shading.h" /* VfSurface, vf_slot_surface, vf_cluster_surface */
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

/* The rays of one packet: constants per lane. */
typedef struct {
  vfloat ox, oy, oz, dx, dy, dz;       /* voxel-space origin and direction */
  vfloat wox, woy, woz, wdx, wdy, wdz; /* world origin and unit direction */
  vfloat ix, iy, iz;                   /* 1 / direction, 0 on parallel axes */
  vfloat t0, t1, dt, inv_dt;           /* segments */
  vfloat vox_per_mm, depth_per_mm;     /* voxels and depth (mm) per mm along the ray */
  VfpView view; /* toward the viewer, and the directional lights' half vectors */
} VfPacket;

/* The gradient (gx, gy, gz) of every lane, trilinear from the float4 volume with vf_lerp4's
   blends (y and z first, on both x corners at once): a row's two corners are one 32-byte
   load. Lane by lane (every lane's corner index is a valid voxel; the caller masks the
   lanes it does not use), through private memory into three vectors. 32-bit gathers of
   half pairs, a plane per component, were slower (65.7 against 54.8 ms a frame), and half4
   rows were no faster than float4 rows. */
VF_FN float4 vfp_lerp4_rows(const __global float* grads, int at, int sy, int sz, float fx, float fy,
                            float fz) {
  const __global float* b = grads + (long)at * 4;
  const float8 r00 = vload8(0, b), r10 = vload8(0, b + sy * 4);
  const float8 r01 = vload8(0, b + sz * 4), r11 = vload8(0, b + (sz + sy) * 4);
  const float8 c = mix(mix(r00, r10, fy), mix(r01, r11, fy), fz);
  return mix(c.lo, c.hi, fx);
}
/* The lanes' float4 results to three vectors: through private memory, then shuffles. Only
   the lanes in `vis` read (the others get 0): a branch per lane was 4% faster on SRI24 T1
   than reading all 16 (45.0 against 47.0 ms, alternating runs). */
typedef union {
  float4 lane[VF_PACKET];
  float16 row[VF_PACKET / 4];
} VfLanes4;
VF_FN void vfp_gradients(const __global float* grads, const long* base, vint vol, vint at, vint sy,
                         vint sz, vfloat fx, vfloat fy, vfloat fz, vfloat* gx, vfloat* gy,
                         vfloat* gz, vfloat* gm, vint vis) {
  VfLanes4 u;
  /* lane k reads gradient volume vol.k, at float offset base[vol.k] of grads */
#define VF_G(k, c)                                                                            \
  u.lane[k] = vis.c ? vfp_lerp4_rows(grads + base[vol.c], at.c, sy.c, sz.c, fx.c, fy.c, fz.c) \
                    : (float4)(0.0f)
  VF_G(0, s0);
  VF_G(1, s1);
  VF_G(2, s2);
  VF_G(3, s3);
  VF_G(4, s4);
  VF_G(5, s5);
  VF_G(6, s6);
  VF_G(7, s7);
#if VF_PACKET == 16
  VF_G(8, s8);
  VF_G(9, s9);
  VF_G(10, sa);
  VF_G(11, sb);
  VF_G(12, sc);
  VF_G(13, sd);
  VF_G(14, se);
  VF_G(15, sf);
#endif
#undef VF_G
  const float16 r0 = u.row[0], r1 = u.row[1];
#if VF_PACKET == 16
  const float16 r2 = u.row[2], r3 = u.row[3];
  *gx = (vfloat)(r0.s048c, r1.s048c, r2.s048c, r3.s048c);
  *gy = (vfloat)(r0.s159d, r1.s159d, r2.s159d, r3.s159d);
  *gz = (vfloat)(r0.s26ae, r1.s26ae, r2.s26ae, r3.s26ae);
  *gm = (vfloat)(r0.s37bf, r1.s37bf, r2.s37bf, r3.s37bf);
#else
  *gx = (vfloat)(r0.s048c, r1.s048c);
  *gy = (vfloat)(r0.s159d, r1.s159d);
  *gz = (vfloat)(r0.s26ae, r1.s26ae);
  *gm = (vfloat)(r0.s37bf, r1.s37bf);
#endif
}

/* The packet's rays, lane k at pixel (tx + k % VF_TILE_W, ty + k / VF_TILE_W): vf_ray_setup
   lane-wise (camera ray, clipped to the volume box, segments, the first and last that may be
   occupied), the same operations in the same order, without contraction where the scalar
   code's products and sums sit in separate helpers. [first, last) is empty for a lane outside
   the image or whose ray misses the volume or every occupied brick. */
VF_FN void vfp_setup(__constant const RaycastParams* p, int tx, int ty, VfPacket* q, vint* first,
                     vint* last) {
#pragma OPENCL FP_CONTRACT OFF
#if VF_PACKET == 16
  const vint lx = (vint)(0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3);
  const vint ly = (vint)(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3);
#else
  const vint lx = (vint)(0, 1, 2, 3, 0, 1, 2, 3), ly = (vint)(0, 0, 0, 0, 1, 1, 1, 1);
#endif
  const vint px = tx + lx, py = ty + ly;
  /* vf_camera_ray */
  const vfloat u = 2.0f * (vf_cvt_f(px) + 0.5f) / (float)p->width - 1.0f;
  const vfloat v = 1.0f - 2.0f * (vf_cvt_f(py) + 0.5f) / (float)p->height;
  const vfloat ofx = p->right[0] * u + p->up[0] * v, ofy = p->right[1] * u + p->up[1] * v,
               ofz = p->right[2] * u + p->up[2] * v;
  const float ortho = (float)p->ortho, persp = 1.0f - ortho;
  const vfloat wox = p->eye[0] + ofx * ortho, woy = p->eye[1] + ofy * ortho,
               woz = p->eye[2] + ofz * ortho;
  q->wox = wox, q->woy = woy, q->woz = woz;
  vfloat wdx = p->forward[0] + ofx * persp, wdy = p->forward[1] + ofy * persp,
         wdz = p->forward[2] + ofz * persp;
  {
#pragma OPENCL FP_CONTRACT ON
    const vfloat len = native_sqrt(wdx * wdx + wdy * wdy + wdz * wdz); /* vf_length */
    const vfloat inv = 1.0f / len;
    wdx *= inv;
    wdy *= inv;
    wdz *= inv;
    /* vf_xform with w2v: a point (w = 1) and a direction (w = 0) */
    __constant const float* m = p->w2v;
    q->ox = m[0] * wox + m[1] * woy + m[2] * woz + m[3];
    q->oy = m[4] * wox + m[5] * woy + m[6] * woz + m[7];
    q->oz = m[8] * wox + m[9] * woy + m[10] * woz + m[11];
    q->dx = m[0] * wdx + m[1] * wdy + m[2] * wdz;
    q->dy = m[4] * wdx + m[5] * wdy + m[6] * wdz;
    q->dz = m[8] * wdx + m[9] * wdy + m[10] * wdz;
  }
  q->wdx = wdx, q->wdy = wdy, q->wdz = wdz;
  q->depth_per_mm = wdx * p->forward[0] + wdy * p->forward[1] + wdz * p->forward[2]; /* vf_dot */
  q->view.vx = -wdx, q->view.vy = -wdy, q->view.vz = -wdz;
  vfp_half_vectors(p, &q->view);
  /* vf_clip_box */
  const float lo[3] = {-0.5f, -0.5f, -0.5f};
  const float hi[3] = {(float)p->dims[0] - 0.5f, (float)p->dims[1] - 0.5f,
                       (float)p->dims[2] - 0.5f};
  vint alive = (px < p->width) & (py < p->height) &
               vfp_clip_range(lo, hi, q->ox, q->oy, q->oz, q->dx, q->dy, q->dz, &q->t0, &q->t1);
  {
#pragma OPENCL FP_CONTRACT ON
    q->vox_per_mm = native_sqrt(q->dx * q->dx + q->dy * q->dy + q->dz * q->dz);
  }
  q->dt = p->step_vox / q->vox_per_mm;
  q->inv_dt = 1.0f / q->dt;
  q->ix = vfp_inverse(q->dx), q->iy = vfp_inverse(q->dy), q->iz = vfp_inverse(q->dz);
  const vint steps = vf_cvt_i(ceil((q->t1 - q->t0) / q->dt));
  vint i = 0, end = steps;
  if (p->brick > 0) { /* vf_occupied_segments */
    const float olo[3] = {p->occ_lo[0], p->occ_lo[1], p->occ_lo[2]};
    const float ohi[3] = {p->occ_hi[0], p->occ_hi[1], p->occ_hi[2]};
    vfloat a, b;
    alive &= vfp_clip_range(olo, ohi, q->ox, q->oy, q->oz, q->dx, q->dy, q->dz, &a, &b);
    i = vf_cvt_i(vfp_max(vfp_floor((a - q->t0) / q->dt - 0.5f), (vfloat)0.0f));
    end = vf_cvt_i(vfp_min(vfp_floor((b - q->t0) / q->dt + 0.5f) + 2.0f, vf_cvt_f(steps)));
  }
  /* A lane without a ray samples nothing and keeps finite values. */
  const vfloat zero = 0.0f;
  q->ox = select(zero, q->ox, alive), q->oy = select(zero, q->oy, alive);
  q->oz = select(zero, q->oz, alive), q->dx = select(zero, q->dx, alive);
  q->dy = select(zero, q->dy, alive), q->dz = select(zero, q->dz, alive);
  q->ix = select(zero, q->ix, alive), q->iy = select(zero, q->iy, alive);
  q->iz = select(zero, q->iz, alive), q->t0 = select(zero, q->t0, alive);
  q->t1 = select(zero, q->t1, alive), q->dt = select(zero, q->dt, alive);
  q->inv_dt = select(zero, q->inv_dt, alive);
  *first = select((vint)0, i, alive);
  *last = select((vint)0, end, alive);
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

/* Per-frame constants of the march. */
typedef struct {
  int sy, sz;            /* index steps to the upper y and z corners (x: 1) */
  float mx, my, mz;      /* the last voxel index per axis */
  float cx, cy, cz;      /* the last lower-corner index per axis */
  float inv_ref, b, ib;  /* 1 / ref_mm, brick edge and its reciprocal */
  long nvox;             /* voxels per property volume */
  long gbase[VF_NPROPS]; /* float offset of each slot's gradient volume */
#if VF_GRAD_OTF          /* what the gradients on the fly read */
  __constant const RaycastParams* p;
  const __global float* props;
#endif
#if VF_OWN_GRIDS /* the same per slot, on its own grid */
  int osy[VF_NPROPS], osz[VF_NPROPS];
  float omx[VF_NPROPS], omy[VF_NPROPS], omz[VF_NPROPS];
  float ocx[VF_NPROPS], ocy[VF_NPROPS], ocz[VF_NPROPS];
#endif
} VfConsts;
/* Where each lane's march stands. */
typedef struct {
  vint i, last, live; /* next segment, end, the ray goes on */
  vfloat occ_end;     /* where the ray leaves the brick last found occupied */
#if VF_FUSION == VF_FUSION_CLASS || VF_ISO
  vfloat prev[VF_NPROPS], prev_t; /* the sample before (Eq. 6's dp/dt, iso's crossings), its t */
  vint started;                   /* a sample before exists */
#endif
} VfMarchState;
/* The segments a packet takes in one step: lanes in `take`, their segment bounds and
   middle, trilinear corner and weights, and the sampled value. */
typedef struct {
  vint take, at;
  vfloat ta, tb, tm, fx, fy, fz, v[VF_NPROPS];
  VfpPlace place; /* world position and depth (point lights, attenuation, depth cueing) */
#if VF_GRAD_OTF
  vfloat vx, vy, vz; /* voxel position of the sample (gradients on the fly) */
#endif
#if VF_OWN_GRIDS /* each slot's corner, weights and whether it lies in its own box */
  vint oat[VF_NPROPS], oin[VF_NPROPS];
  vfloat ofx[VF_NPROPS], ofy[VF_NPROPS], ofz[VF_NPROPS];
#endif
} VfTaken;

/* The gradient of slot j (per lane) at the segments taken: on one grid at the shared corner,
   on their own grids at slot j's own corner (0 outside its box). */
VF_FN void vfp_slot_gradients(const __global float* grads, const VfConsts* c, const VfTaken* t,
                              vint j, vfloat* gx, vfloat* gy, vfloat* gz, vfloat* gm, vint vis) {
#if VF_GRAD_OTF
  /* on the fly (vf_gradient_otf, the one-ray kernel's code): each lane in vis in turn, at
     its sample's voxel position; |g| its length, 0 elsewhere */
  VfLanesI V, J;
  VfLanesF X, Y, Z, M, PX, PY, PZ;
  V.v = vis, J.v = j, PX.v = t->vx, PY.v = t->vy, PZ.v = t->vz;
  for (int l = 0; l < VF_PACKET; ++l) {
    VfVec3 g = vf_vec3(0.0f, 0.0f, 0.0f);
    if (V.s[l])
      g = vf_gradient_otf(c->p, c->props, c->nvox, vf_vec3(PX.s[l], PY.s[l], PZ.s[l]),
                          VF_GRAD_METHOD, VF_GRAD_FIELD, J.s[l]);
    X.s[l] = g.x, Y.s[l] = g.y, Z.s[l] = g.z, M.s[l] = V.s[l] ? vf_length(g) : 0.0f;
  }
  *gx = X.v, *gy = Y.v, *gz = Z.v, *gm = M.v;
#elif VF_OWN_GRIDS
  vint at = t->oat[0], sy = c->osy[0], sz = c->osz[0], in = t->oin[0];
  vfloat fx = t->ofx[0], fy = t->ofy[0], fz = t->ofz[0];
  for (int k = 1; k < VF_NPROPS; ++k) {
    const vint on = j == k;
    at = select(at, t->oat[k], on), in = select(in, t->oin[k], on);
    sy = select(sy, (vint)c->osy[k], on), sz = select(sz, (vint)c->osz[k], on);
    fx = select(fx, t->ofx[k], on), fy = select(fy, t->ofy[k], on), fz = select(fz, t->ofz[k], on);
  }
  vfp_gradients(grads, c->gbase, j, at, sy, sz, fx, fy, fz, gx, gy, gz, gm, vis & in);
#else
  vfp_gradients(grads, c->gbase, j, t->at, (vint)c->sy, (vint)c->sz, t->fx, t->fy, t->fz, gx, gy,
                gz, gm, vis);
#endif
}

/* vf_lerp_at lane-wise on one grid: the clamped position's lower corner `at` and weights. */
VF_FN void vfp_corner(const VfConsts* c, vfloat x, vfloat y, vfloat z, vint* at, vfloat* fx,
                      vfloat* fy, vfloat* fz) {
  const vfloat px = vfp_min(vfp_max(x, (vfloat)0.0f), (vfloat)c->mx),
               py = vfp_min(vfp_max(y, (vfloat)0.0f), (vfloat)c->my),
               pz = vfp_min(vfp_max(z, (vfloat)0.0f), (vfloat)c->mz);
  const vint x0 = vf_cvt_i(vfp_min(px, (vfloat)c->cx)), y0 = vf_cvt_i(vfp_min(py, (vfloat)c->cy)),
             z0 = vf_cvt_i(vfp_min(pz, (vfloat)c->cz));
  *fx = px - vf_cvt_f(x0);
  *fy = py - vf_cvt_f(y0);
  *fz = pz - vf_cvt_f(z0);
  *at = x0 + y0 * c->sy + z0 * c->sz;
}
/* vf_lerp of each slot's property volume at corner `at`, weights fx, fy, fz, into v. */
VF_FN void vfp_lerp_slots(__constant const RaycastParams* p, const __global float* props,
                          const VfConsts* c, vint at, vfloat fx, vfloat fy, vfloat fz, vfloat* v) {
  for (int k = 0; k < VF_NPROPS; ++k) {
    const __global float* vol = props + p->active[k] * c->nvox;
    vfloat v000, v100, v010, v110, v001, v101, v011, v111;
    vfp_gather2(vol, at, &v000, &v100);
    vfp_gather2(vol, at + c->sy, &v010, &v110);
    vfp_gather2(vol, at + c->sz, &v001, &v101);
    vfp_gather2(vol, at + c->sz + c->sy, &v011, &v111);
    const vfloat c00 = v000 + fx * (v100 - v000), c10 = v010 + fx * (v110 - v010);
    const vfloat c01 = v001 + fx * (v101 - v001), c11 = v011 + fx * (v111 - v011);
    const vfloat c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    v[k] = c0 + fz * (c1 - c0);
  }
}

/* One step of every live lane (vf_march_step up to the sample): a lane entering an empty
   brick jumps to the first segment past it and takes nothing; the others take segment i,
   sampled at its middle, and move on to i + 1. */
VF_FN VfTaken vfp_take(__constant const RaycastParams* p, const __global float* props,
                       const __global uchar* occ, const VfConsts* c, const VfPacket* q,
                       VfMarchState* st) {
  VfTaken t;
  t.ta = q->t0 + vf_cvt_f(st->i) * q->dt;
  t.tb = vfp_min(t.ta + q->dt, q->t1);
  t.tm = 0.5f * (t.ta + t.tb);
  vfloat x, y, z;
  {
    /* vf_add(ov, vf_scale(dv, tm)): a product, then a sum, not fused */
#pragma OPENCL FP_CONTRACT OFF
    x = q->ox + q->dx * t.tm, y = q->oy + q->dy * t.tm, z = q->oz + q->dz * t.tm;
#if VF_GRAD_OTF
    t.vx = x, t.vy = y, t.vz = z;
#endif
#if VF_NEED_POS /* vf_add(o, vf_scale(d, tm)), tm * depth_per_mm */
    t.place.x = q->wox + q->wdx * t.tm, t.place.y = q->woy + q->wdy * t.tm;
    t.place.z = q->woz + q->wdz * t.tm, t.place.depth = t.tm * q->depth_per_mm;
#else
    t.place.x = t.place.y = t.place.z = t.place.depth = 0.0f;
#endif
  }
  t.take = st->live;
  if (p->brick > 0) {
    /* A brick is looked up once per entry (vf_march_step). */
    const vint look = st->live & ~(t.tm < st->occ_end);
    if (vfp_any(look)) {
      const vfloat exit = vfp_min(vfp_min(vfp_slab_exit(c->b, c->ib, x, q->ox, q->ix),
                                          vfp_slab_exit(c->b, c->ib, y, q->oy, q->iy)),
                                  vfp_slab_exit(c->b, c->ib, z, q->oz, q->iz));
      const vint o = vfp_gather_occ(occ, vfp_brick_index(p, x, y, z));
      st->occ_end = select(st->occ_end, exit, look & (o != 0));
      const vint empty = look & (o == 0);
      const vint next = -vf_cvt_i(vfp_floor((q->t0 - exit) * q->inv_dt + 0.5f));
      st->i = select(st->i, max(st->i, next - 1) + 1, empty);
      st->live = select(st->live, st->i < st->last, empty);
      t.take = st->live & ~empty;
#if VF_FUSION == VF_FUSION_CLASS
      /* skipped samples are transparent and have p = 0 (vf_march_step) */
      for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], (vfloat)0.0f, empty);
      st->prev_t = select(st->prev_t, q->t0 + (vf_cvt_f(st->i) - 0.5f) * q->dt, empty);
      st->started |= empty;
#elif VF_ISO
      st->started &= ~empty; /* vf_march_iso reads the sample before the next one again */
#endif
    }
  }
  vfp_corner(c, x, y, z, &t.at, &t.fx, &t.fy, &t.fz);
#if VF_OWN_GRIDS
  /* vf_own_value of each slot: its own position, box test, corner and weights;
     own_dims[k][3]: 0 test the box, 1 the whole reference box lies in this one's, 2 the slot
     lies on the reference grid itself (the shared corner above serves it) */
  for (int k = 0; k < VF_NPROPS; ++k) {
    if (p->own_dims[k][3] == 2) {
      t.oin[k] = (vint)-1;
      t.oat[k] = t.at, t.ofx[k] = t.fx, t.ofy[k] = t.fy, t.ofz[k] = t.fz;
    } else {
      __constant const float* m = p->own_r2o[k];
      const vfloat qx = m[0] * x + m[1] * y + m[2] * z + m[3];
      const vfloat qy = m[4] * x + m[5] * y + m[6] * z + m[7];
      const vfloat qz = m[8] * x + m[9] * y + m[10] * z + m[11];
      t.oin[k] = p->own_dims[k][3]
                     ? (vint)-1
                     : (qx >= -0.5f) & (qx <= c->omx[k] + 0.5f) & (qy >= -0.5f) &
                           (qy <= c->omy[k] + 0.5f) & (qz >= -0.5f) & (qz <= c->omz[k] + 0.5f);
      const vfloat px = vfp_min(vfp_max(qx, (vfloat)0.0f), (vfloat)c->omx[k]),
                   py = vfp_min(vfp_max(qy, (vfloat)0.0f), (vfloat)c->omy[k]),
                   pz = vfp_min(vfp_max(qz, (vfloat)0.0f), (vfloat)c->omz[k]);
      const vint x0 = vf_cvt_i(vfp_min(px, (vfloat)c->ocx[k])),
                 y0 = vf_cvt_i(vfp_min(py, (vfloat)c->ocy[k])),
                 z0 = vf_cvt_i(vfp_min(pz, (vfloat)c->ocz[k]));
      t.ofx[k] = px - vf_cvt_f(x0);
      t.ofy[k] = py - vf_cvt_f(y0);
      t.ofz[k] = pz - vf_cvt_f(z0);
      t.oat[k] = x0 + y0 * c->osy[k] + z0 * c->osz[k];
    }
    const __global float* vol = props + p->own_at[k];
    const int sy = c->osy[k], sz = c->osz[k];
    vfloat v000, v100, v010, v110, v001, v101, v011, v111;
    vfp_gather2(vol, t.oat[k], &v000, &v100);
    vfp_gather2(vol, t.oat[k] + sy, &v010, &v110);
    vfp_gather2(vol, t.oat[k] + sz, &v001, &v101);
    vfp_gather2(vol, t.oat[k] + sz + sy, &v011, &v111);
    const vfloat fx = t.ofx[k], fy = t.ofy[k], fz = t.ofz[k];
    const vfloat c00 = v000 + fx * (v100 - v000), c10 = v010 + fx * (v110 - v010);
    const vfloat c01 = v001 + fx * (v101 - v001), c11 = v011 + fx * (v111 - v011);
    const vfloat c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
    t.v[k] = p->own_dims[k][3] ? c0 + fz * (c1 - c0)
                               : select((vfloat)0.0f, c0 + fz * (c1 - c0), t.oin[k]);
  }
#else
  vfp_lerp_slots(p, props, c, t.at, t.fx, t.fy, t.fz, t.v);
#endif
#if VF_ISO
  /* vf_march_iso: a ray's first segment is its own predecessor (no crossing); a lane
     starting elsewhere (its first occupied segment, or past a skip) samples the middle of
     the segment before */
  const vint fresh = t.take & ~st->started;
  if (vfp_any(fresh)) {
    const vint first = fresh & (st->i == 0), again = fresh & (st->i != 0);
    for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], t.v[k], first);
    st->prev_t = select(st->prev_t, t.tm, first);
    if (vfp_any(again)) {
      const vfloat pt = q->t0 + (vf_cvt_f(st->i) - 0.5f) * q->dt;
      vfloat bx, by, bz, bfx, bfy, bfz, bv[VF_NPROPS];
      {
#pragma OPENCL FP_CONTRACT OFF
        bx = q->ox + q->dx * pt, by = q->oy + q->dy * pt, bz = q->oz + q->dz * pt;
      }
      vint bat;
      vfp_corner(c, bx, by, bz, &bat, &bfx, &bfy, &bfz);
      vfp_lerp_slots(p, props, c, bat, bfx, bfy, bfz, bv);
      for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], bv[k], again);
      st->prev_t = select(st->prev_t, pt, again);
    }
    st->started |= t.take;
  }
#endif
#if VF_FUSION == VF_FUSION_CLASS
  /* a ray's first sample has no predecessor: f'(k) = 0 */
  const vint first = t.take & ~st->started;
  for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], t.v[k], first);
  st->prev_t = select(st->prev_t, t.tm - q->dt, first);
  st->started |= t.take;
#endif
  st->i = select(st->i, st->i + 1, t.take);
  st->live = select(st->live, st->i < st->last, t.take);
  return t;
}

#include "common/packet_mix.h"

#if VF_ISO
#include "common/iso.h"
/* Lane l of v. */
VF_FN float vfp_lane(vfloat v, int l) {
  VfLanesF u;
  u.v = v;
  return u.s[l];
}
/* vf_march_iso's segment for the lanes in `cross` (some slot's p_k crosses p->iso between
   the sample before and this one): each lane's surfaces refined, shaded and composited into
   its colour (ar..aa) and depth z by common/iso.h, one lane at a time (crossings are few;
   the march that finds them runs on the packet). */
VF_FN void vfp_iso_lanes(__constant const RaycastParams* p, const __global float* props,
                         const VfConsts* c, const VfPacket* q, const VfMarchState* st,
                         const VfTaken* t, vint cross, vfloat* ar, vfloat* ag, vfloat* ab,
                         vfloat* aa, vfloat* z) {
  VfLanesI X;
  VfLanesF R, G, B, A, Z;
  X.v = cross, R.v = *ar, G.v = *ag, B.v = *ab, A.v = *aa, Z.v = *z;
  for (int l = 0; l < VF_PACKET; ++l) {
    if (!X.s[l]) continue;
    float fa[VF_NPROPS], fb[VF_NPROPS];
    for (int k = 0; k < VF_NPROPS; ++k)
      fa[k] = vfp_lane(st->prev[k], l), fb[k] = vfp_lane(t->v[k], l);
    const VfVec3 ov = vf_vec3(vfp_lane(q->ox, l), vfp_lane(q->oy, l), vfp_lane(q->oz, l));
    const VfVec3 dv = vf_vec3(vfp_lane(q->dx, l), vfp_lane(q->dy, l), vfp_lane(q->dz, l));
    const VfVec3 d = vf_vec3(vfp_lane(q->wdx, l), vfp_lane(q->wdy, l), vfp_lane(q->wdz, l));
    const VfIsoLights lights = {
        vf_vec3(vfp_lane(q->wox, l), vfp_lane(q->woy, l), vfp_lane(q->woz, l)), d,
        vfp_lane(q->depth_per_mm, l),
        (VF_POINT_LIGHTS ? VF_ISO_POINT : 0) | (VF_ATTEN ? VF_ISO_ATTEN : 0) |
            (VF_DEPTH_CUE ? VF_ISO_CUE : 0)};
    VfRgba acc = vf_rgba(R.s[l], G.s[l], B.s[l], A.s[l]);
    vf_iso_segment(p, props, c->nvox, VF_NPROPS, ov, dv, vf_scale(d, -1.0f),
                   vfp_lane(st->prev_t, l), fa, vfp_lane(t->tm, l), fb, VF_SURFACES, lights, &acc,
                   &Z.s[l]);
    R.s[l] = acc.r, G.s[l] = acc.g, B.s[l] = acc.b, A.s[l] = acc.a;
  }
  *ar = R.v, *ag = G.v, *ab = B.v, *aa = A.v, *z = Z.v;
}
#endif

__kernel void raycast_packet(__global const float* props, __global const float* grads,
                             __global const float* tf, __global const uchar* occ,
                             __constant RaycastParams* p, __global float4* out,
                             __global float* depth, __global int* samples,
                             __global const float* mags) {
  const int tx = get_global_id(0) * VF_TILE_W, ty = get_global_id(1) * VF_TILE_H;
  VfPacket q;
  vint first, last;
  vfp_setup(p, tx, ty, &q, &first, &last);
  VfConsts c;
  c.sy = p->dims[0];
  c.sz = p->dims[0] * p->dims[1];
  c.mx = (float)(p->dims[0] - 1), c.my = (float)(p->dims[1] - 1), c.mz = (float)(p->dims[2] - 1);
  c.cx = vf_max(c.mx - 1.0f, 0.0f), c.cy = vf_max(c.my - 1.0f, 0.0f);
  c.cz = vf_max(c.mz - 1.0f, 0.0f);
  c.inv_ref = 1.0f / p->ref_mm;
  c.b = (float)p->brick, c.ib = 1.0f / c.b;
  c.nvox = (long)p->dims[0] * p->dims[1] * p->dims[2];
#if VF_GRAD_OTF
  c.p = p, c.props = props;
#endif
  for (int k = 0; k < VF_NPROPS; ++k) {
#if VF_OWN_GRIDS
    __constant const int* n = p->own_dims[k];
    c.gbase[k] = (long)p->own_gat[k] * 4;
    c.osy[k] = n[0], c.osz[k] = n[0] * n[1];
    c.omx[k] = (float)(n[0] - 1), c.omy[k] = (float)(n[1] - 1), c.omz[k] = (float)(n[2] - 1);
    c.ocx[k] = vf_max(c.omx[k] - 1.0f, 0.0f), c.ocy[k] = vf_max(c.omy[k] - 1.0f, 0.0f);
    c.ocz[k] = vf_max(c.omz[k] - 1.0f, 0.0f);
#elif VF_GRAD_NORM /* the norm's one gradient volume serves every slot */
    c.gbase[k] = 0;
#else
    c.gbase[k] = k * c.nvox * 4;
#endif
  }
  VfMarchState st;
  st.i = first;
  st.last = last;
  st.live = st.i < st.last;
  st.occ_end = -HUGE_VALF;
#if VF_FUSION == VF_FUSION_CLASS || VF_ISO
  for (int k = 0; k < VF_NPROPS; ++k) st.prev[k] = 0.0f;
  st.prev_t = q.t0;
  st.started = 0;
#endif
  vint n = 0;
  vfloat ar = 0.0f, ag = 0.0f, ab = 0.0f, aa = 0.0f, z = HUGE_VALF;
  while (vfp_any(st.live)) {
    VfTaken cur = vfp_take(p, props, occ, &c, &q, &st);
#if VF_ISO
    /* the lanes where some slot crosses p->iso since the sample before */
    vint cross = 0;
    for (int k = 0; k < VF_NPROPS; ++k) cross |= (st.prev[k] >= p->iso) ^ (cur.v[k] >= p->iso);
    cross &= cur.take;
    if (vfp_any(cross)) vfp_iso_lanes(p, props, &c, &q, &st, &cur, cross, &ar, &ag, &ab, &aa, &z);
    n -= cur.take;
    st.live &= ~(cur.take & (aa >= p->term_alpha)); /* early ray termination */
    for (int k = 0; k < VF_NPROPS; ++k) st.prev[k] = select(st.prev[k], cur.v[k], cur.take);
    st.prev_t = select(st.prev_t, cur.tm, cur.take);
#else
    if (vfp_any(cur.take)) {
#if VF_FUSION == VF_FUSION_CLASS
      /* Eq. 6 (common/material_ops.h); jc the chosen material (its surface) */
      vfloat cr, cg, cb, a;
      const vint jc = vfp_mat_class(p, cur.v, st.prev, (cur.tm - st.prev_t) * q.vox_per_mm,
                                    VF_NPROPS, &cr, &cg, &cb, &a);
      vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
      const vfloat alpha = vfp_correct_alpha(a, (cur.tb - cur.ta) * c.inv_ref);
      const vint vis = cur.take & (a > 0.0f);
      if (vfp_any(vis)) {
#elif VF_MATERIALS
      /* Eq. 7 (common/material_ops.h) */
      vfloat cr, cg, cb, a;
      vfp_mat_composed(p, cur.v, VF_NPROPS, &cr, &cg, &cb, &a);
      vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
#if VF_FUSION == VF_FUSION_GRADIENT
      /* Eq. 8: alpha times |G| normalised by the density's global range (Eq. 9) */
      vfp_slot_gradients(grads, &c, &cur, (vint)0, &gx, &gy, &gz, &gm, cur.take);
      a *= vfp_mat_gradient_weight(p, gm);
#endif
      const vfloat alpha = vfp_correct_alpha(a, (cur.tb - cur.ta) * c.inv_ref);
      const vint vis = cur.take & (a > 0.0f);
      if (vfp_any(vis)) {
#elif VF_CHANNEL_MIX
      /* the MPP methods (common/packet_mix.h), shading included */
      vfloat cr, cg, cb, a;
      vfp_mix(p, tf, grads, mags, &c, &q, &cur, &cr, &cg, &cb, &a);
      const vfloat alpha = vfp_correct_alpha(a, (cur.tb - cur.ta) * c.inv_ref);
      {
#else
      /* vf_tf_lookup of the chosen slot j's table (host/render/raycast/raycast_packet.cpp's planar
         layout, 4 planes a slot): opacity first, colour only when some lane is visible. The
         OPP decision (max; proportional is max for OPP): PF on the values, MF on the
         materials' opacities; the first slot on a tie, as vf_argmax; fixed: the slot
         p->decision_index, whatever the method. */
      vint j = 0, e = 0;
      vfloat f = 0.0f, a = 0.0f;
#if VF_DECISION == VF_DECISION_FIXED
      const int jf = p->decision_index;
      j = (vint)jf;
      vfloat x = cur.v[0];
      for (int k = 1; k < VF_NPROPS; ++k) x = k == jf ? cur.v[k] : x;
      vfp_tf_alpha_at(tf, j, x, (vfloat)p->tf_range[jf][0], (vfloat)p->tf_range[jf][1], &e, &f, &a);
#elif VF_DECISION == VF_DECISION_RANGES || VF_DECISION == VF_DECISION_EXPR
      /* the range table's or the expression's slot; every slot's opacity first (MF's rules
         may read them) */
      vint ek[VF_NPROPS];
      vfloat fk[VF_NPROPS], ak[VF_NPROPS];
      for (int k = 0; k < VF_NPROPS; ++k) vfp_tf_alpha(p, tf, k, cur.v[k], &ek[k], &fk[k], &ak[k]);
      VF_DECISION_RGBA(C, ek, fk, ak); /* the materials' colours, if the rules read them */
#if VF_DECISION == VF_DECISION_RANGES
      j = vfp_range_slot(p, vfp_range_row(p, cur.v, cur.v, ak, C, VF_RANGE_RULES, VF_RANGE_TERMS));
#else
      j = vfp_expr_slot(cur.v, cur.v, ak, C);
#endif
      e = ek[0], f = fk[0], a = ak[0];
      for (int k = 1; k < VF_NPROPS; ++k) {
        const vint on = j == k;
        e = select(e, ek[k], on), f = select(f, fk[k], on), a = select(a, ak[k], on);
      }
#elif VF_NPROPS > 1 && VF_FUSION == VF_FUSION_MF_OPP
      for (int k = 0; k < VF_NPROPS; ++k) {
        vint ek;
        vfloat fk, ak;
        vfp_tf_alpha(p, tf, k, cur.v[k], &ek, &fk, &ak);
        const vint up = k == 0 ? (vint)-1 : ak > a;
        j = select(j, (vint)k, up);
        e = select(e, ek, up);
        f = select(f, fk, up);
        a = select(a, ak, up);
      }
#else
      vfloat x = cur.v[0];
      for (int k = 1; k < VF_NPROPS; ++k) {
        const vint up = cur.v[k] > x;
        j = select(j, (vint)k, up);
        x = select(x, cur.v[k], up);
      }
      vfloat vlo = p->tf_range[0][0], vscale = p->tf_range[0][1];
      for (int k = 1; k < VF_NPROPS; ++k) {
        vlo = select(vlo, (vfloat)p->tf_range[k][0], j == k);
        vscale = select(vscale, (vfloat)p->tf_range[k][1], j == k);
      }
      vfp_tf_alpha_at(tf, j, x, vlo, vscale, &e, &f, &a);
#endif
      e += j * (4 * VF_TF_SIZE);
      const vfloat alpha = vfp_correct_alpha(a, (cur.tb - cur.ta) * c.inv_ref);
      const vint vis = cur.take & (a > 0.0f);
      vfloat cr = 0.0f, cg = 0.0f, cb = 0.0f;
      if (vfp_any(vis)) {
        vfp_tf_colour(tf, e, f, &cr, &cg, &cb);
#endif
#if VF_SHADES && !VF_CHANNEL_MIX
#if !VF_MATERIALS
        vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
#endif
#if VF_LIT && VF_FUSION != VF_FUSION_GRADIENT /* the gradient-weighted opacity has it */
#if VF_MATERIALS
        const vint j = 0; /* the density's one gradient volume */
#endif
        vfp_slot_gradients(grads, &c, &cur, j, &gx, &gy, &gz, &gm, vis);
#endif
        /* the precomputed gradients (the channel's, or composed: the density's) are in
           world units, as raycast_render's; the surface (vf_material_surface's): the chosen
           slot's, the class decision's material, or composed the materials' mixed by
           proportional weights of their probabilities */
#if VF_FUSION == VF_FUSION_CLASS
        const VfpSurface surf = vfp_chosen_surface(p, jc);
#elif VF_MATERIALS && VF_SURFACES
        vfloat wk[VF_NPROPS];
        vfp_proportional(cur.v, VF_NPROPS, wk);
        const VfpSurface surf = vfp_mixed_surface(p, wk);
#elif VF_MATERIALS
        const VfpSurface surf = vfp_surface(vf_cluster_surface(p));
#else
        const VfpSurface surf = vfp_chosen_surface(p, j);
#endif
        vfp_shade_sample(p, VF_SHADING, VF_POINT_LIGHTS, VF_ATTEN, VF_DEPTH_CUE, surf.ka, surf.kd,
                         surf.ks, surf.shininess, a, &cr, &cg, &cb, gx, gy, gz, &q.view,
                         &cur.place);
#endif
      }
#if VF_VOIDS && !VF_MATERIALS
      /* vf_sample_void: a sample touching a non-finite voxel (NaN in props) is transparent */
      vint hole = 0;
      for (int k = 0; k < VF_NPROPS; ++k) hole |= isnan(cur.v[k]);
      cr = select(cr, (vfloat)0.0f, hole), cg = select(cg, (vfloat)0.0f, hole);
      cb = select(cb, (vfloat)0.0f, hole), a = select(a, (vfloat)0.0f, hole);
      const vfloat alpha_s = select(alpha, (vfloat)0.0f, hole);
#else
      const vfloat alpha_s = alpha;
#endif
      /* vf_composite_as on the lanes that sampled */
      vfp_accumulate(VF_SHADING == VF_SHADE_EMISSION, cur.take, cr, cg, cb, a, alpha_s,
                     (cur.tb - cur.ta) * c.inv_ref, &ar, &ag, &ab, &aa);
      n -= cur.take; /* a true lane is -1 */
      z = select(z, cur.tm, cur.take & (z == HUGE_VALF) & (aa >= p->depth_alpha));
      const vint opaque = cur.take & (aa >= p->term_alpha); /* early ray termination */
      st.live &= ~opaque;
#if VF_FUSION == VF_FUSION_CLASS
      for (int k = 0; k < VF_NPROPS; ++k) st.prev[k] = select(st.prev[k], cur.v[k], cur.take);
      st.prev_t = select(st.prev_t, cur.tm, cur.take);
#endif
    }
#endif
  }
  VfLanesF R, G, B, A, Zd;
  VfLanesI N;
  R.v = ar, G.v = ag, B.v = ab, A.v = aa, Zd.v = z, N.v = n;
  for (int k = 0; k < VF_PACKET; ++k) {
    const int px = tx + k % VF_TILE_W, py = ty + k / VF_TILE_W;
    if (px >= p->width || py >= p->height) continue;
    const VfRgba fin = vf_finish(p, vf_rgba(R.s[k], G.s[k], B.s[k], A.s[k]));
    const int at = py * p->width + px;
    out[at] = (float4)(fin.r, fin.g, fin.b, fin.a);
    depth[at] = Zd.s[k];
    samples[at] = N.s[k];
  }
}
