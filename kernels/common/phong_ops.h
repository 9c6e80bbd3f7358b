/* voxfuse: expanded at every inclusion */
/* Phong with directional lights, lane-generic (common/lane_ops.h's conventions): shading.h's
   vf_phong_core for one lane (vf_phong, the one-ray kernels and the reference) and
   raycast_packet.cl's vfp_phong_core for packets; included between lane_one.h or
   lane_packet.h and lane_end.h, after raycast_shared.h.
   (r, g, b) <- clamp(k_a c + sum_l I_l (k_d c max(N.L, 0) + k_s max(N.H_l, 0)^shininess)),
   with N the gradient (gx, gy, gz) normalised and turned to face the viewer (V), the view
   direction where the gradient is 0 (a homogeneous interior is lit as if facing the eye),
   and H_l the unit half vector of light l (0 where L_l = -V). */
VF_FN void VF_L(phong_core)(VF_CONSTANT const RaycastParams* p, float ka, float kd, float ks,
                            float shininess, VF_LF* r, VF_LF* g, VF_LF* b, VF_LF gx, VF_LF gy,
                            VF_LF gz, VF_LF vx, VF_LF vy, VF_LF vz, const VF_LF* hx,
                            const VF_LF* hy, const VF_LF* hz) {
  const VF_LF len2 = gx * gx + gy * gy + gz * gz, inv = vf_rsqrt(len2);
  const VF_LI flat = VF_LNOT(vf_sqrt(len2) > 1e-20f);
  VF_LF nx = VF_LSEL(gx * inv, vx, flat), ny = VF_LSEL(gy * inv, vy, flat),
        nz = VF_LSEL(gz * inv, vz, flat);
  const VF_LI back = nx * vx + ny * vy + nz * vz < 0.0f;
  nx = VF_LSEL(nx, -nx, back);
  ny = VF_LSEL(ny, -ny, back);
  nz = VF_LSEL(nz, -nz, back);
  VF_LF cr = ka * *r, cg = ka * *g, cb = ka * *b;
  /* x^s by repeated squaring for a whole s up to 1024 (exact to rounding and ~8 % of a
     shaded frame cheaper than exp2(s log2 x)), else exp2(s log2 x) for x > 0 */
  const vf_int e0 = (vf_int)shininess;
  const vf_int squaring = !((float)e0 != shininess || e0 < 0 || e0 > 1024);
  for (vf_int l = 0; l < p->lights; ++l) {
    const float Lx = p->light_dir[l][0], Ly = p->light_dir[l][1], Lz = p->light_dir[l][2];
    const VF_LF diff = kd * VF_L(max)(nx * Lx + ny * Ly + nz * Lz, (VF_LF)0.0f);
    const VF_LF nh = VF_L(max)(nx * hx[l] + ny * hy[l] + nz * hz[l], (VF_LF)0.0f);
    VF_LF pw;
    if (!squaring) {
      pw = VF_LSEL((VF_LF)0.0f, VF_L(fast_exp2)(shininess * VF_L(fast_log2)(nh)), nh > 0.0f);
    } else {
      VF_LF base = nh;
      pw = (VF_LF)1.0f;
      for (vf_int e = e0; e > 0; e >>= 1) {
        if (e & 1) pw *= base;
        base *= base;
      }
    }
    const VF_LF spec = ks * pw;
    cr += p->light_col[l][0] * (diff * *r + spec);
    cg += p->light_col[l][1] * (diff * *g + spec);
    cb += p->light_col[l][2] * (diff * *b + spec);
  }
  *r = VF_L(clamp01)(cr);
  *g = VF_L(clamp01)(cg);
  *b = VF_L(clamp01)(cb);
}
