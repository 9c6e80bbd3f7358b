/* voxfuse: expanded at every inclusion */
/* The first paper's transfer functions over probability slots (section 4.3), written once
   over common/lane_ops.h's lane macros: fusion.h includes them with one lane (the one-ray
   kernel and the reference: vf_mat_composed, ...), kernels/raycast_packet.cl with VF_PACKET
   lanes (vfp_mat_composed, ...). Needs RaycastParams. No include guard. */

/* Eq. 7 over n slots of probabilities prob: C = sum C_k p_k, alpha = sum alpha_k p_k, each
   clamped to [0, 1]. */
VF_FN void VF_L(mat_composed)(VF_CONSTANT const RaycastParams* p, const VF_LF* prob, vf_int n,
                              VF_LF* r, VF_LF* g, VF_LF* b, VF_LF* a) {
  VF_LF cr = 0.0f, cg = 0.0f, cb = 0.0f, ca = 0.0f;
  for (vf_int k = 0; k < n; ++k) {
    cr += p->material[k][0] * prob[k];
    cg += p->material[k][1] * prob[k];
    cb += p->material[k][2] * prob[k];
    ca += p->material[k][3] * prob[k];
  }
  *r = VF_L(clamp01)(cr), *g = VF_L(clamp01)(cg), *b = VF_L(clamp01)(cb);
  *a = VF_L(clamp01)(ca);
}

/* Eq. 9: |G_s|' = (|G_s| - |G|min) / (|G|max - |G|min), clamped to [0, 1]; 0 without a range.
   Eq. 8's opacity is alpha_s times it. */
VF_FN VF_LF VF_L(mat_gradient_weight)(VF_CONSTANT const RaycastParams* p, VF_LF gmag) {
  const float span = p->gmax - p->gmin;
  return span > 0.0f ? VF_L(clamp01)((gmag - p->gmin) / span) : (VF_LF)0.0f;
}

/* Eq. 6 over n slots: j = argmax_k dp_k/dt, dp_k/dt = (v_k - prev_k) / dt_vox (the first on
   a tie, as vf_argmax); C = C_j, alpha = alpha_j clamp(dp_j/dt / slope). Returns j. */
VF_FN VF_LI VF_L(mat_class)(VF_CONSTANT const RaycastParams* p, const VF_LF* v, const VF_LF* prev,
                            VF_LF dt_vox, vf_int n, VF_LF* r, VF_LF* g, VF_LF* b, VF_LF* a) {
  VF_LF best = (v[0] - prev[0]) / dt_vox;
  VF_LF cr = p->material[0][0], cg = p->material[0][1], cb = p->material[0][2],
        am = p->material[0][3];
  VF_LI j = 0;
  for (vf_int k = 1; k < n; ++k) {
    const VF_LF d = (v[k] - prev[k]) / dt_vox;
    const VF_LI up = d > best;
    best = VF_LSEL(best, d, up);
    j = VF_LSEL(j, (VF_LI)k, up);
    cr = VF_LSEL(cr, (VF_LF)p->material[k][0], up);
    cg = VF_LSEL(cg, (VF_LF)p->material[k][1], up);
    cb = VF_LSEL(cb, (VF_LF)p->material[k][2], up);
    am = VF_LSEL(am, (VF_LF)p->material[k][3], up);
  }
  *r = cr, *g = cg, *b = cb;
  *a = am * VF_L(clamp01)(best / p->class_slope);
  return j;
}
