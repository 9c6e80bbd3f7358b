/* voxfuse: expanded at every inclusion */
/* The shading functions of a sample, lane-generic (common/lane_ops.h's conventions): shading.h's
   one-lane instance (vf_shade_sample, behind vf_shade_rgba: the one-ray kernels and the
   reference) and raycast_packet.cl's packet instance (vfp_shade_sample); included between
   lane_one.h or lane_packet.h and lane_end.h, after raycast_shared.h.
   Phong: (r, g, b) <- clamp(k_a c + sum_l att_l I_l (k_d c max(N.L_l, 0) +
   k_s max(N.H_l, 0)^shininess)), with N the gradient (gx, gy, gz) normalised and turned to
   face the viewer (V), the view direction where the gradient is 0 (a homogeneous interior is
   lit as if facing the eye), and H_l the unit half vector of light l (0 where L_l = -V). With
   point lights (`point`), a light whose light_dir[l][3] is 1 sits at light_dir[l] (world mm;
   L = normalize(light - x), d = |light - x|, V where x is the light), a directional one
   (w = 0) shines along light_dir[l] from d = the sample's depth; with attenuation (`atten`)
   att_l = att(d), else 1. The hybrid model mixes the material's colour and the lit one by
   the gradient's strength; depth cueing blends the result toward the background. `model`,
   `point`, `atten` and `cue` are build-time constants in the kernels. */

/* Where a ray looks from: the unit vector toward the viewer and each light's unit half
   vector with it (directional lights: constant along a ray). */
typedef struct {
  VF_LF vx, vy, vz;
  VF_LF hx[VF_RC_MAX_LIGHTS], hy[VF_RC_MAX_LIGHTS], hz[VF_RC_MAX_LIGHTS];
} VF_LT(View);
/* A sample's world position (mm) and depth along the view direction (mm). */
typedef struct {
  VF_LF x, y, z, depth;
} VF_LT(Place);

/* The unit half vector H = (L + V) / |L + V|, 0 where L = -V. */
VF_FN void VF_L(half_vector)(VF_LF lx, VF_LF ly, VF_LF lz, VF_LF vx, VF_LF vy, VF_LF vz, VF_LF* hx,
                             VF_LF* hy, VF_LF* hz) {
  const VF_LF x = lx + vx, y = ly + vy, z = lz + vz;
  const VF_LF hl = vf_sqrt(x * x + y * y + z * z);
  const VF_LI some = hl > 1e-20f;
  const VF_LF inv = 1.0f / hl;
  *hx = VF_LSEL((VF_LF)0.0f, x * inv, some);
  *hy = VF_LSEL((VF_LF)0.0f, y * inv, some);
  *hz = VF_LSEL((VF_LF)0.0f, z * inv, some);
}
/* Each light's half vector with the view (v->vx, vy, vz set). */
VF_FN void VF_L(half_vectors)(VF_CONSTANT const RaycastParams* p, VF_LT(View) * v) {
  for (vf_int l = 0; l < p->lights; ++l) {
    const VF_LF lx = (VF_LF)p->light_dir[l][0], ly = (VF_LF)p->light_dir[l][1],
                lz = (VF_LF)p->light_dir[l][2];
    VF_L(half_vector)(lx, ly, lz, v->vx, v->vy, v->vz, &v->hx[l], &v->hy[l], &v->hz[l]);
  }
}

/* x^s for x in [0, 1]: by repeated squaring for a whole s up to 1024 (exact to rounding and
   ~8 % of a shaded frame cheaper than exp2(s log2 x)), else exp2(s log2 x) for x > 0. The
   same s in every lane (one lane, or one surface for the packet) takes one exponent's
   squarings; per-lane s (a chosen slot's or mixed coefficients) each lane's. */
VF_FN VF_LF VF_L(pow_shininess)(VF_LF x, VF_LF s) {
  const float s0 = VF_LFIRST(s);
  if (!VF_LANY(s != s0)) {
    const vf_int e0 = (vf_int)s0;
    if ((float)e0 != s0 || e0 < 0 || e0 > 1024)
      return VF_LSEL((VF_LF)0.0f, VF_L(fast_exp2)(s * VF_L(fast_log2)(x)), x > 0.0f);
    VF_LF base = x, pw = (VF_LF)1.0f;
    for (vf_int e = e0; e > 0; e >>= 1) {
      if (e & 1) pw *= base;
      base *= base;
    }
    return pw;
  }
  const VF_LI e0 = VF_LCVT_I(VF_L(min)(VF_L(max)(s, (VF_LF)0.0f), (VF_LF)2048.0f));
  const VF_LI whole = (VF_LCVT_F(e0) == s) & (e0 <= 1024);
  VF_LF out = (VF_LF)0.0f;
  if (VF_LANY(VF_LNOT(whole)))
    out = VF_LSEL((VF_LF)0.0f, VF_L(fast_exp2)(s * VF_L(fast_log2)(x)), x > 0.0f);
  if (VF_LANY(whole)) {
    VF_LI e = VF_LSEL((VF_LI)0, e0, whole);
    VF_LF base = x, pw = (VF_LF)1.0f;
    while (VF_LANY(e > 0)) {
      pw = VF_LSEL(pw, pw * base, (e & 1) != 0);
      base *= base;
      e = e >> 1;
    }
    out = VF_LSEL(out, pw, whole);
  }
  return out;
}

/* att(d) = 1 / (a + b d + c d^2), never above 1 / a's floor of 1e-6. */
VF_FN VF_LF VF_L(attenuation)(VF_CONSTANT const RaycastParams* p, VF_LF d) {
  return 1.0f / VF_L(max)(p->atten[0] + d * (p->atten[1] + d * p->atten[2]), (VF_LF)1e-6f);
}

/* Phong of the colour (r, g, b) with the coefficients ka, kd, ks, shininess (per lane). */
VF_FN void VF_L(phong_core)(VF_CONSTANT const RaycastParams* p, VF_LF ka, VF_LF kd, VF_LF ks,
                            VF_LF shininess, VF_LF* r, VF_LF* g, VF_LF* b, VF_LF gx, VF_LF gy,
                            VF_LF gz, const VF_LT(View) * v, const VF_LT(Place) * at, vf_int point,
                            vf_int atten) {
  const VF_LF vx = v->vx, vy = v->vy, vz = v->vz;
  const VF_LF len2 = gx * gx + gy * gy + gz * gz, inv = vf_rsqrt(len2);
  const VF_LI flat = VF_LNOT(vf_sqrt(len2) > 1e-20f);
  VF_LF nx = VF_LSEL(gx * inv, vx, flat), ny = VF_LSEL(gy * inv, vy, flat),
        nz = VF_LSEL(gz * inv, vz, flat);
  const VF_LI back = nx * vx + ny * vy + nz * vz < 0.0f;
  nx = VF_LSEL(nx, -nx, back);
  ny = VF_LSEL(ny, -ny, back);
  nz = VF_LSEL(nz, -nz, back);
  VF_LF cr = ka * *r, cg = ka * *g, cb = ka * *b;
  for (vf_int l = 0; l < p->lights; ++l) {
    VF_LF lx = (VF_LF)p->light_dir[l][0], ly = (VF_LF)p->light_dir[l][1],
          lz = (VF_LF)p->light_dir[l][2];
    VF_LF hx = v->hx[l], hy = v->hy[l], hz = v->hz[l], d = at->depth;
    if (point && p->light_dir[l][3] != 0.0f) { /* a position */
      const VF_LF tx = lx - at->x, ty = ly - at->y, tz = lz - at->z;
      const VF_LF tl = vf_sqrt(tx * tx + ty * ty + tz * tz);
      const VF_LI there = VF_LNOT(tl > 1e-20f); /* the sample is at the light */
      const VF_LF it = 1.0f / tl;
      lx = VF_LSEL(tx * it, vx, there);
      ly = VF_LSEL(ty * it, vy, there);
      lz = VF_LSEL(tz * it, vz, there);
      VF_L(half_vector)(lx, ly, lz, vx, vy, vz, &hx, &hy, &hz);
      d = tl;
    }
    const VF_LF a = atten ? VF_L(attenuation)(p, d) : (VF_LF)1.0f;
    const VF_LF diff = kd * VF_L(max)(nx * lx + ny * ly + nz * lz, (VF_LF)0.0f);
    const VF_LF nh = VF_L(max)(nx * hx + ny * hy + nz * hz, (VF_LF)0.0f);
    const VF_LF spec = ks * VF_L(pow_shininess)(nh, shininess);
    cr += a * p->light_col[l][0] * (diff * *r + spec);
    cg += a * p->light_col[l][1] * (diff * *g + spec);
    cb += a * p->light_col[l][2] * (diff * *b + spec);
  }
  *r = VF_L(clamp01)(cr);
  *g = VF_L(clamp01)(cg);
  *b = VF_L(clamp01)(cb);
}

/* Depth cueing: the colour blends toward the background's by
   cue_strength * clamp((depth - near) / (far - near), 0, 1). */
VF_FN void VF_L(depth_cue)(VF_CONSTANT const RaycastParams* p, VF_LF depth, VF_LF* r, VF_LF* g,
                           VF_LF* b) {
  const VF_LF f = p->cue[2] * VF_L(clamp01)((depth - p->cue[0]) * p->cue[1]);
  *r = *r + f * (p->background[0] - *r);
  *g = *g + f * (p->background[1] - *g);
  *b = *b + f * (p->background[2] - *b);
}

/* The shaded colour (r, g, b) of a sample of opacity a under shading model `model`
   (VF_SHADE_*), opacity kept: Phong lights the lanes where a > 0 (an invisible sample needs
   no light); hybrid (surface + volume) takes there C = (1 - s) c + s lit with
   s = clamp(|g| / hybrid_gradient, 0, 1): lit where the gradient is strong, the material's
   own emission in homogeneous interiors; then, with `cue`, depth cueing. */
VF_FN void VF_L(shade_sample)(VF_CONSTANT const RaycastParams* p, vf_int model, vf_int point,
                              vf_int atten, vf_int cue, VF_LF ka, VF_LF kd, VF_LF ks,
                              VF_LF shininess, VF_LF a, VF_LF* r, VF_LF* g, VF_LF* b, VF_LF gx,
                              VF_LF gy, VF_LF gz, const VF_LT(View) * v, const VF_LT(Place) * at) {
  if (model == VF_SHADE_PHONG || model == VF_SHADE_HYBRID) {
    const VF_LI on = a > 0.0f;
    if (VF_LANY(on)) {
      VF_LF lr = *r, lg = *g, lb = *b;
      VF_L(phong_core)(p, ka, kd, ks, shininess, &lr, &lg, &lb, gx, gy, gz, v, at, point, atten);
      if (model == VF_SHADE_HYBRID) {
        const VF_LF s = VF_L(clamp01)(vf_sqrt(gx * gx + gy * gy + gz * gz) * p->hybrid_inv_g);
        lr = *r + s * (lr - *r);
        lg = *g + s * (lg - *g);
        lb = *b + s * (lb - *b);
      }
      *r = VF_LSEL(*r, lr, on);
      *g = VF_LSEL(*g, lg, on);
      *b = VF_LSEL(*b, lb, on);
    }
  }
  if (cue) VF_L(depth_cue)(p, at->depth, r, g, b);
}
