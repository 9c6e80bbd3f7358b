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
   read colours under -D VF_DECISION_COLOURS=1: the materials', in MF and SF, CF's shaded
   ones), the norm's gradient too: the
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
   has ended ride along masked. This file is the kernel and its march loop; the packet's parts
   are common/packet_gather.h (memory access), packet_ray.h (rays, brick lookups, the
   pixels), packet_tables.h (transfer functions, OPP decisions, surfaces), packet_march.h
   (one step of the march), packet_mix.h (the MPP methods and P&GF) and packet_iso.h.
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
#include "common/packet_config.h" /* the options' defaults and checks, the lanes */

/* The per-sample code the one-ray kernel and the reference run too (Phong and the other
   shading functions, the range table's rule, Eqs. 6, 7 and 9), instanced for packets. The
   lane macros, the code over them, their end: in this order. */
/* clang-format off */
#include "common/lane_packet.h"
#include "common/phong_ops.h"
#include "common/decision_lanes.h"
#include "common/material_ops.h"
#include "common/lane_end.h"
/* clang-format on */

/* The packet's own parts: memory access, rays, tables, the march, the channel mixes, the
   iso crossings. */
/* clang-format off */
#include "common/packet_gather.h"
#include "common/packet_ray.h"
#include "common/packet_tables.h"
#include "common/packet_march.h"
#include "common/packet_mix.h"
#include "common/packet_iso.h"
/* clang-format on */

__kernel void raycast_packet(__global const float* props, __global const float* grads,
                             __global const float* tf, __global const uchar* occ,
                             __constant RaycastParams* p, __global float4* out,
                             __global float* depth, __global int* samples,
                             __global const float* mags) {
  const int tx = get_global_id(0) * VF_TILE_W, ty = get_global_id(1) * VF_TILE_H;
  VfPacket q;
  vint first, last;
  vfp_setup(p, tx, ty, &q, &first, &last);
  const VfConsts c = vfp_consts(p, props);
  VfMarchState st = vfp_march_start(&q, first, last);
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
      /* Eq. 6 (common/material_ops.h); pick the chosen material (its surface) */
      vfloat cr, cg, cb, a;
      const vint pick = vfp_mat_class(p, cur.v, st.prev, (cur.tm - st.prev_t) * q.vox_per_mm,
                                      VF_NPROPS, &cr, &cg, &cb, &a);
      vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
      const vfloat alpha = vfp_correct_alpha(a, (cur.tb - cur.ta) * c.inv_ref);
      const vint vis = cur.take & (a > 0.0f);
      if (vfp_any(vis)) {
#elif VF_MATERIALS
      /* Eq. 7 (common/material_ops.h) */
      vfloat cr, cg, cb, a;
      vfp_mat_composed(p, cur.v, VF_NPROPS, &cr, &cg, &cb, &a);
      const vint pick = 0; /* the materials' mixed surface */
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
      /* the OPP decision's slot and vf_tf_lookup of its table (common/packet_tables.h):
         opacity first, colour only when some lane is visible */
      vint e;
      vfloat f, a;
      const vint pick = vfp_table_pick(p, tf, cur.v, &e, &f, &a);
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
        /* the chosen slot's gradient, or the density's one volume; world units, as
           raycast_render's */
        vfp_slot_gradients(grads, &c, &cur, VF_MATERIALS ? (vint)0 : pick, &gx, &gy, &gz, &gm, vis);
#endif
        const VfpSurface surf = vfp_sample_surface(p, cur.v, pick);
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
  vfp_store(p, tx, ty, ar, ag, ab, aa, z, n, out, depth, samples);
}
