/* The packet kernel's channel methods beyond PF-OPP and MF-OPP (kernels/raycast_packet.cl,
   after its gathers, gradients and shading): common/fusion_methods.h's rows lane-wise, with the
   max, proportional, fixed or range-table decision (P&GF-OPP: max, proportional, a fixed
   slot or a range table's); SF-MPP
   and CF-MPP shade channel k with slot k's surface coefficients under -D VF_SURFACES=1 (the
   same for every lane, common/shading.h's vf_slot_surface), the others with the chosen
   slot's or the weights' mix of them, per lane (the cluster's without VF_SURFACES):
     PF-MPP    v = sum w v_k through the study's table (planar slot VF_NPROPS), shaded with
               g = sum w g_k; w from the values
     P&GF-MPP  the same with w from the gradient magnitudes |g_k|
     P&GF-OPP  j = argmax |g_k| (fixed: the given slot): channel j's own table at v_j, shaded
               with g_j
     MF-MPP    m = sum w m_k, colour and opacity, shaded with g = sum w g_k
     SF-MPP    sum w shade(m_k, g_k), colour and opacity mixed separately
     CF-MPP    alpha = sum w a_k, C = sum w a_k shade(m_k, g_k) / alpha
     CF-OPP    under rules reading colours (-D VF_DECISION_COLOURS=1): c_k = shade(m_k, g_k)
               for every k, j from the rules over them, c_j
   MF, SF and CF weigh the materials' opacities a_k = tf_k(v_k).a (shading keeps opacity, so
   CF's shaded opacities are these; CF-OPP is MF-OPP for the same reason and runs the table
   pipeline, but where its rules read the shaded colours). P&GF read every channel's |g| at every
   sample (P&GF-OPP not where every channel is transparent): under -D VF_PGF_MAGS=1 from one float4
   volume holding all of them (2-4 channels on one grid, the kernel's `mags`), then the gradients
   only where a visible lane weighs them; otherwise every channel's gradient, as the one-ray kernel
   does. Each sum runs over the slots in order from 0, as the one-ray kernel's; a slot no visible
   lane weighs is not fetched (its terms are 0). */
#ifndef VOXFUSE_PACKET_MIX_H
#define VOXFUSE_PACKET_MIX_H

#include "packet_tables.h" /* vfp_tf_alpha, vfp_tf_colour, VF_DECISION_RGBA, surfaces */

#if VF_CHANNEL_MIX
#ifndef VF_DECISION
#define VF_DECISION VF_DECISION_MAX
#endif
#if VF_DECISION != VF_DECISION_MAX && VF_DECISION != VF_DECISION_PROPORTIONAL && \
    VF_DECISION != VF_DECISION_FIXED && VF_DECISION != VF_DECISION_RANGES &&     \
    VF_DECISION != VF_DECISION_EXPR
#error "VF_DECISION: the packet kernel's MPP methods take max, proportional, fixed, ranges, expr"
#endif
#if VF_DECISION == VF_DECISION_EXPR && !VF_MIX_OPP && !defined(VF_EXPR_MPP)
#error "VF_DECISION: an MPP method's expression decision without its generated VF_EXPR_MPP"
#endif
#if VF_DECISION == VF_DECISION_EXPR && VF_MIX_OPP && !defined(VF_EXPR_OPP)
#error "VF_DECISION: an OPP method's expression decision without its generated VF_EXPR_OPP"
#endif
#if VF_FUSION == VF_FUSION_CF_OPP && VF_DECISION != VF_DECISION_RANGES && \
    VF_DECISION != VF_DECISION_EXPR
#error "VF_DECISION: CF-OPP takes the packets' mixes only under a user's rules over colours"
#endif

/* vf_decide_mpp lane-wise (common/lane_ops.h's vfp_onehot, vfp_argmax and vfp_proportional,
   the one-ray kernel's code): one-hot of the argmax (the first on a tie); proportional,
   x / sum x over positive x (the argmax's one-hot when none is); fixed; an expression's
   weights or the range table's row of them (over the properties and x: |g| for P&GF, the
   opacities for MF, SF and CF, which is what their rules may read). */
VF_FN void vfp_weights(__constant const RaycastParams* p, const VfTaken* t, const vfloat* x,
                       const vfloat* C, vfloat* w) {
#if VF_DECISION == VF_DECISION_FIXED
  for (int k = 0; k < VF_NPROPS; ++k) w[k] = p->weight[k];
#elif VF_DECISION == VF_DECISION_EXPR && defined(VF_EXPR_MPP)
  vfp_expr_weights(t->v, x, x, C, x, w);
#elif VF_DECISION == VF_DECISION_RANGES
  const vint row = vfp_range_row(p, t->v, x, x, C, VF_RANGE_RULES, VF_RANGE_TERMS);
  for (int k = 0; k < VF_NPROPS; ++k) {
    w[k] = p->range_out[VF_RANGE_RULES][k];
    for (int r = 0; r < VF_RANGE_RULES; ++r)
      w[k] = select(w[k], (vfloat)p->range_out[r][k], row == r);
  }
#elif VF_DECISION == VF_DECISION_PROPORTIONAL
  vfp_proportional(x, VF_NPROPS, w);
#else
  vfp_onehot(vfp_argmax(x, VF_NPROPS), VF_NPROPS, w);
#endif
}

#if VF_SHADES
/* vf_shade of (r, g, b) at opacity a with the gradient (gx, gy, gz) and the coefficients k,
   the same for every lane (vfp_shade_sample: lit where a > 0, then depth-cued). */
VF_FN void vfp_lit(__constant const RaycastParams* p, const VfPacket* q, const VfTaken* t,
                   VfpSurface k, vfloat a, vfloat gx, vfloat gy, vfloat gz, vfloat* r, vfloat* g,
                   vfloat* b) {
  vfp_shade_sample(p, VF_SHADING, VF_POINT_LIGHTS, VF_ATTEN, VF_DEPTH_CUE, k.ka, k.kd, k.ks,
                   k.shininess, a, r, g, b, gx, gy, gz, &q->view, &t->place);
}
#endif

#if (VF_FUSION == VF_FUSION_CF_MPP || VF_FUSION == VF_FUSION_CF_OPP) && VF_DECISION_COLOURS
/* CF's n pipelines before its decision, whose rules read their shaded colours: slot k's
   material (entry e[k], fraction f[k], opacity a[k]) shaded with its own surface and
   gradient, into C (rgba, 4 a slot), as vf_cf_mpp shades every m_i first. */
VF_FN void vfp_cf_colours(__constant const RaycastParams* p, const __global float* tf,
                          const __global float* grads, const VfConsts* c, const VfPacket* q,
                          const VfTaken* t, const vint* e, const vfloat* f, const vfloat* a,
                          vfloat* C) {
  vfp_decision_rgba(tf, e, f, a, C);
#if VF_SHADES
  for (int k = 0; k < VF_NPROPS; ++k) {
    vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
#if VF_LIT
    const vint vis = t->take & (a[k] > 0.0f);
    if (vfp_any(vis)) vfp_slot_gradients(grads, c, t, (vint)k, &gx, &gy, &gz, &gm, vis);
#endif
    vfp_lit(p, q, t, vfp_surface(vf_slot_surface(p, VF_SURFACES, k)), a[k], gx, gy, gz, &C[4 * k],
            &C[4 * k + 1], &C[4 * k + 2]);
  }
#endif
}
#endif

/* The sample's straight colour (r, g, b) and opacity a of every lane that takes one. */
VF_FN void vfp_mix(__constant const RaycastParams* p, const __global float* tf,
                   const __global float* grads, const __global float* mags, const VfConsts* c,
                   const VfPacket* q, const VfTaken* t, vfloat* r, vfloat* g, vfloat* b,
                   vfloat* a) {
  vfloat w[VF_NPROPS], x[VF_NPROPS];
  *r = 0.0f, *g = 0.0f, *b = 0.0f, *a = 0.0f;
#if VF_FUSION == VF_FUSION_PGF_OPP
  /* The result is channel j's material: where every channel's is transparent, so is the
     sample, whatever |g| decides, and no gradient is read. */
  vint ek[VF_NPROPS], some = 0;
  vfloat fk[VF_NPROPS], ak[VF_NPROPS];
  for (int k = 0; k < VF_NPROPS; ++k) {
    vfp_tf_alpha(p, tf, k, t->v[k], &ek[k], &fk[k], &ak[k]);
    some |= ak[k] > 0.0f;
  }
  const vint need = t->take & some;
  if (!vfp_any(need)) return;
#elif VF_PGF
  const vint need = t->take;
#endif
#if VF_PGF && VF_PGF_MAGS
  /* every channel's |g| from mags, the float4 volume of them (one read for all; the same
     values as each gradient's fourth component), the gradients themselves only where a lane
     is visible and weighs them */
  {
    const long at0[1] = {0};
    vfloat m[4];
    vfp_gradients(mags, at0, (vint)0, t->at, (vint)c->sy, (vint)c->sz, t->fx, t->fy, t->fz, &m[0],
                  &m[1], &m[2], &m[3], need);
    for (int k = 0; k < VF_NPROPS; ++k) x[k] = m[k];
  }
#elif VF_PGF /* every channel's gradient, its magnitude deciding */
  vfloat gxs[VF_NPROPS], gys[VF_NPROPS], gzs[VF_NPROPS];
  for (int k = 0; k < VF_NPROPS; ++k)
    vfp_slot_gradients(grads, c, t, (vint)k, &gxs[k], &gys[k], &gzs[k], &x[k], need);
#endif
#if VF_FUSION == VF_FUSION_PGF_MPP
  vfp_weights(p, t, x, 0, w);
#endif
#if VF_FUSION == VF_FUSION_CF_OPP
  /* vf_cf_opp under rules that read its pipelines' shaded colours: every slot's material
     shaded first, then the rule's slot j, its shaded colour and opacity */
  vint e[VF_NPROPS];
  vfloat f[VF_NPROPS], C[4 * VF_NPROPS];
  for (int k = 0; k < VF_NPROPS; ++k) vfp_tf_alpha(p, tf, k, t->v[k], &e[k], &f[k], &x[k]);
  vfp_cf_colours(p, tf, grads, c, q, t, e, f, x, C);
#if VF_DECISION == VF_DECISION_RANGES
  const vint j =
      vfp_range_slot(p, vfp_range_row(p, t->v, t->v, x, C, VF_RANGE_RULES, VF_RANGE_TERMS));
#else
  const vint j = vfp_expr_slot(t->v, t->v, x, C);
#endif
  *r = C[0], *g = C[1], *b = C[2], *a = x[0];
  for (int k = 1; k < VF_NPROPS; ++k) {
    const vint on = j == k;
    *r = select(*r, C[4 * k], on), *g = select(*g, C[4 * k + 1], on);
    *b = select(*b, C[4 * k + 2], on), *a = select(*a, x[k], on);
  }
#elif VF_FUSION == VF_FUSION_PGF_OPP
  /* j = argmax |g_k| (the first on a tie; proportional is max for OPP; fixed: the given
     slot): its material and gradient (lanes outside `need` keep j = 0, transparent) */
  vint j = 0, e = ek[0];
  vfloat best = x[0], f = fk[0];
  *a = ak[0];
#if !VF_PGF_MAGS
  vfloat gx = gxs[0], gy = gys[0], gz = gzs[0];
#endif
#if VF_DECISION == VF_DECISION_RANGES
  const vint jr =
      vfp_range_slot(p, vfp_range_row(p, t->v, x, x, 0, VF_RANGE_RULES, VF_RANGE_TERMS));
#elif VF_DECISION == VF_DECISION_EXPR
  const vint jr = vfp_expr_slot(t->v, x, x, 0);
#endif
  for (int k = 1; k < VF_NPROPS; ++k) {
#if VF_DECISION == VF_DECISION_RANGES || VF_DECISION == VF_DECISION_EXPR
    const vint on = jr == k;
#else
    const vint on =
        VF_DECISION == VF_DECISION_FIXED ? (vint)(k == p->decision_index ? -1 : 0) : x[k] > best;
#endif
    best = select(best, x[k], on);
    j = select(j, (vint)k, on);
    e = select(e, ek[k], on);
    f = select(f, fk[k], on);
    *a = select(*a, ak[k], on);
#if !VF_PGF_MAGS
    gx = select(gx, gxs[k], on), gy = select(gy, gys[k], on), gz = select(gz, gzs[k], on);
#endif
  }
  const vint vis = t->take & (*a > 0.0f);
  if (!vfp_any(vis)) return;
  vfp_tf_colour(tf, e + j * (4 * VF_TF_SIZE), f, r, g, b);
#if VF_SHADES
#if VF_PGF_MAGS
  vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
#if VF_LIT
  vfp_slot_gradients(grads, c, t, j, &gx, &gy, &gz, &gm, vis);
#endif
#endif
  vfp_lit(p, q, t, vfp_chosen_surface(p, j), *a, gx, gy, gz, r, g, b);
#endif
#elif VF_FUSION == VF_FUSION_PF_MPP || VF_FUSION == VF_FUSION_PGF_MPP
#if VF_FUSION == VF_FUSION_PF_MPP
  for (int k = 0; k < VF_NPROPS; ++k) x[k] = t->v[k];
  vfp_weights(p, t, x, 0, w);
#endif
  vfloat v = 0.0f;
  for (int k = 0; k < VF_NPROPS; ++k) v += w[k] * t->v[k];
  vint e;
  vfloat f;
  vfp_tf_alpha_at(tf, (vint)VF_NPROPS, v, (vfloat)p->tf_range[VF_TF_GLOBAL][0],
                  (vfloat)p->tf_range[VF_TF_GLOBAL][1], &e, &f, a);
  const vint vis = t->take & (*a > 0.0f);
  if (!vfp_any(vis)) return;
  vfp_tf_colour(tf, e + VF_NPROPS * (4 * VF_TF_SIZE), f, r, g, b);
#else
  vint e[VF_NPROPS];
  vfloat f[VF_NPROPS];
  for (int k = 0; k < VF_NPROPS; ++k) vfp_tf_alpha(p, tf, k, t->v[k], &e[k], &f[k], &x[k]);
#if VF_FUSION == VF_FUSION_CF_MPP && VF_DECISION_COLOURS
  vfloat C[4 * VF_NPROPS]; /* the shaded colours the rules read, then the mix's */
  vfp_cf_colours(p, tf, grads, c, q, t, e, f, x, C);
#else
  VF_DECISION_RGBA(C, e, f, x); /* the materials' colours, if the rules read them */
#endif
  vfp_weights(p, t, x, C, w);
  for (int k = 0; k < VF_NPROPS; ++k) *a += w[k] * x[k];
  const vint vis = t->take & (*a > 0.0f);
  if (!vfp_any(vis)) return;
#if VF_FUSION == VF_FUSION_CF_MPP
  vfloat wa_sum = 0.0f;
#endif
  for (int k = 0; k < VF_NPROPS; ++k) {
    if (!vfp_any(vis & (w[k] != 0.0f))) continue;
    vfloat mr, mg, mb;
#if VF_FUSION == VF_FUSION_CF_MPP && VF_DECISION_COLOURS /* shaded before the decision */
    mr = C[4 * k], mg = C[4 * k + 1], mb = C[4 * k + 2];
#else
    vfp_tf_colour(tf, e[k] + k * (4 * VF_TF_SIZE), f[k], &mr, &mg, &mb);
#endif
#if VF_SHADES && VF_FUSION != VF_FUSION_MF_MPP && \
    !(VF_FUSION == VF_FUSION_CF_MPP && VF_DECISION_COLOURS) /* SF, CF: shade each */
    vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f, gm;
#if VF_LIT
    vfp_slot_gradients(grads, c, t, (vint)k, &gx, &gy, &gz, &gm, vis);
#endif
    vfp_lit(p, q, t, vfp_surface(vf_slot_surface(p, VF_SURFACES, k)), x[k], gx, gy, gz, &mr, &mg,
            &mb);
#endif
#if VF_FUSION == VF_FUSION_CF_MPP /* premultiplied */
    const vfloat wk = w[k] * x[k];
    wa_sum += wk;
#else
    const vfloat wk = w[k];
#endif
    *r += wk * mr;
    *g += wk * mg;
    *b += wk * mb;
  }
#if VF_FUSION == VF_FUSION_CF_MPP
  const vfloat inv = select((vfloat)0.0f, 1.0f / wa_sum, wa_sum > 0.0f);
  *r *= inv, *g *= inv, *b *= inv;
#endif
#endif
#if VF_SHADES && (VF_FUSION == VF_FUSION_MF_MPP || VF_FUSION == VF_FUSION_PF_MPP || \
                  VF_FUSION == VF_FUSION_PGF_MPP)
  /* the mix shaded with the mixed gradient */
  vfloat gx = 0.0f, gy = 0.0f, gz = 0.0f;
  for (int k = 0; VF_LIT && k < VF_NPROPS; ++k) {
#if VF_PGF && !VF_PGF_MAGS
    const vfloat kx = gxs[k], ky = gys[k], kz = gzs[k];
#else
    /* only the lanes that weigh slot k read its gradient (the others add 0 either way) */
    const vint weighs = vis & (w[k] != 0.0f);
    if (!vfp_any(weighs)) continue;
    vfloat kx, ky, kz, km;
    vfp_slot_gradients(grads, c, t, (vint)k, &kx, &ky, &kz, &km, weighs);
#endif
    gx += kx * w[k];
    gy += ky * w[k];
    gz += kz * w[k];
  }
  vfp_lit(p, q, t, vfp_mixed_surface(p, w), *a, gx, gy, gz, r, g, b);
#endif
}
#endif

#endif
