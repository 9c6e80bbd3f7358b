/* voxfuse: expanded at every inclusion */
/* Lane-generic per-sample helpers, written once for every traversal: included by portable.h
   with one lane (float, the one-ray kernels and the C++ references: vf_min, vf_floor, ...)
   and by lanes.h with VF_PACKET lanes (floatN, the packet kernel: vfp_min, vfp_floor, ...).
   Each inclusion sits between lane_one.h or lane_packet.h, which define, and lane_end.h:
     VF_LF, VF_LI        the lane types of floats and of masks / ints
     VF_L(name)          the instance's name of a helper
     VF_LT(Name)         the instance's name of a type (VfName, VfpName)
     VF_LSEL(a, b, m)    per lane m ? b : a (m a comparison's result)
     VF_LNOT(m)          per lane !m
     VF_LANY(m)          whether some lane of m is set
     VF_LCVT_F, VF_LCVT_I, VF_LAS_F, VF_LAS_I   conversions and bit casts per lane
     VF_LFIRST(x)        the first lane's value (a float)
   Both instances run the same operations in the same order, so a packet lane gives the
   one-ray kernel's value bit for bit. No include guard: included once per lane width. */

/* Plain compare-and-select: fmin/fmax are library calls with NaN rules on both compilers
   (PLT calls in the C++ reference), which showed up at the top of the ray caster's profile. */
VF_FN VF_LF VF_L(min)(VF_LF a, VF_LF b) {
  return VF_LSEL(b, a, a < b);
}
VF_FN VF_LF VF_L(max)(VF_LF a, VF_LF b) {
  return VF_LSEL(b, a, a > b);
}
VF_FN VF_LF VF_L(clamp01)(VF_LF v) {
  return VF_L(min)(VF_L(max)(v, (VF_LF)0.0f), (VF_LF)1.0f);
}

/* floor for |x| < 2^31 (voxel, brick and table coordinates): truncate, then step down for
   negative non-integers. Branch-free on both compilers; PoCL's floor was a library sequence
   with three range branches, called several times per ray-casting sample. */
VF_FN VF_LF VF_L(floor)(VF_LF x) {
  const VF_LF t = VF_LCVT_F(VF_LCVT_I(x));
  return VF_LSEL(t, t - 1.0f, t > x);
}

/* log2 and exp2 from the float's bits and a least-squares polynomial (|error| < 6e-6 for
   log2 of normal x, < 3e-7 relative for exp2 on [-126, 0]): both compilers' exp2/log2 are
   library calls, and they took ~40% of an unshaded sample on PoCL. */
VF_FN VF_LF VF_L(fast_log2)(VF_LF x) {
  const VF_LI bits = VF_LAS_I(x);
  const VF_LF e = VF_LCVT_F(((bits >> 23) & 255) - 127);
  const VF_LF m = VF_LAS_F((bits & 0x007fffff) | 0x3f800000) - 1.0f; /* [0, 1) */
  const VF_LF p =
      1.4426932f +
      m * (-0.72116221f +
           m * (0.47770163f +
                m * (-0.33923252f + m * (0.21556228f + m * (-0.096044578f + m * 0.020483472f)))));
  return e + m * p; /* log2(1 + m) = m p(m) */
}
VF_FN VF_LF VF_L(fast_exp2)(VF_LF y) {
  y = VF_L(max)(y, (VF_LF)-126.0f);
  const VF_LF fi = VF_L(floor)(y), f = y - fi; /* f in [0, 1) */
  const VF_LF p =
      0.9999999f +
      f * (0.69315462f +
           f * (0.24014079f + f * (0.055863258f + f * (0.0089462249f + f * 0.0018951086f))));
  return p * VF_LAS_F((VF_LCVT_I(fi) + 127) << 23);
}

/* Opacity of a segment of length_mm when alpha is the opacity of ref_mm of the material:
   1 - (1 - alpha)^(length / ref) (the step correction of docs/fusion.md). Empty space skips
   exp2 and log2 (every lane empty, for a packet). */
VF_FN VF_LF VF_L(correct_alpha)(VF_LF alpha, VF_LF length_ratio) {
  const VF_LF a = VF_L(clamp01)(alpha);
  const VF_LI some = a > 0.0f;
  if (!VF_LANY(some)) return (VF_LF)0.0f;
  const VF_LF c = 1.0f - VF_L(fast_exp2)(length_ratio * VF_L(fast_log2)(1.0f - a));
  return VF_LSEL(VF_LSEL(c, (VF_LF)1.0f, a >= 1.0f), (VF_LF)0.0f, VF_LNOT(some));
}

/* Front-to-back compositing of a sample (r, g, b, a) whose segment has the step-corrected
   opacity alpha into the premultiplied (ar, ag, ab, aa), on the lanes in `take`:
   C += (1 - A) alpha c, A += (1 - A) alpha; emission only (`emit`): C += max(a, 0)
   length_ratio c, absorbing nothing, while A still records coverage (the alpha channel and
   depth). */
VF_FN void VF_L(accumulate)(vf_int emit, VF_LI take, VF_LF r, VF_LF g, VF_LF b, VF_LF a,
                            VF_LF alpha, VF_LF length_ratio, VF_LF* ar, VF_LF* ag, VF_LF* ab,
                            VF_LF* aa) {
  const VF_LF w = VF_LSEL((VF_LF)0.0f, (1.0f - *aa) * alpha, take);
  const VF_LF e = emit ? VF_LSEL((VF_LF)0.0f, VF_L(max)(a, (VF_LF)0.0f) * length_ratio, take) : w;
  *ar += e * r;
  *ag += e * g;
  *ab += e * b;
  *aa += w;
}

/* 1 / d, 0 on an axis the ray runs parallel to. */
VF_FN VF_LF VF_L(inverse)(VF_LF d) {
  return VF_LSEL(1.0f / d, (VF_LF)0.0f, vf_fabs(d) < 1e-12f);
}

/* --- Clipping: the ray o + t*d (voxel space, t in mm) against the slab lo..hi of one axis:
   narrows [tn, tf]; a ray parallel to the slab keeps its range and is marked `out` when it
   lies outside. */
VF_FN void VF_L(clip_axis)(float lo, float hi, VF_LF o, VF_LF d, VF_LF* tn, VF_LF* tf, VF_LI* out) {
  const VF_LI par = vf_fabs(d) < 1e-12f;
  *out |= par & ((o < lo) | (o > hi));
  const VF_LF inv = 1.0f / d;
  const VF_LF ta = (lo - o) * inv, tb = (hi - o) * inv;
  const VF_LI swap = ta > tb;
  *tn = VF_LSEL(VF_L(max)(*tn, VF_LSEL(ta, tb, swap)), *tn, par);
  *tf = VF_LSEL(VF_L(min)(*tf, VF_LSEL(tb, ta, swap)), *tf, par);
}
/* Against the box lo..hi, t >= 0: whether the ray meets it, with the range in *t0, *t1. */
VF_FN VF_LI VF_L(clip_range)(const float* lo, const float* hi, VF_LF ox, VF_LF oy, VF_LF oz,
                             VF_LF dx, VF_LF dy, VF_LF dz, VF_LF* t0, VF_LF* t1) {
  VF_LF tn = 0.0f, tf = 3.0e38f;
  VF_LI out = 0;
  VF_L(clip_axis)(lo[0], hi[0], ox, dx, &tn, &tf, &out);
  VF_L(clip_axis)(lo[1], hi[1], oy, dy, &tn, &tf, &out);
  VF_L(clip_axis)(lo[2], hi[2], oz, dz, &tn, &tf, &out);
  *t0 = tn;
  *t1 = tf;
  return VF_LNOT(out) & (tn < tf);
}

/* --- Decision weights over n inputs x (properties, |g|, opacities): the one-ray kernel's
   and the references' max and proportional decisions (common/fusion.h), and the packet
   kernel's (common/packet_mix.h) --- */
/* The index of the largest input, the first on a tie (a NaN never wins). */
VF_FN VF_LI VF_L(argmax)(const VF_LF* x, vf_int n) {
  VF_LI j = 0;
  VF_LF best = x[0];
  for (vf_int i = 1; i < n; ++i) {
    const VF_LI up = x[i] > best;
    j = VF_LSEL(j, (VF_LI)i, up);
    best = VF_LSEL(best, x[i], up);
  }
  return j;
}
/* w = the one-hot of index j. */
VF_FN void VF_L(onehot)(VF_LI j, vf_int n, VF_LF* w) {
  for (vf_int i = 0; i < n; ++i) w[i] = VF_LSEL((VF_LF)0.0f, (VF_LF)1.0f, j == i);
}
/* w_i = x_i / sum x over positive inputs; all weight on the argmax when none is positive. */
VF_FN void VF_L(proportional)(const VF_LF* x, vf_int n, VF_LF* w) {
  VF_L(onehot)(VF_L(argmax)(x, n), n, w);
  VF_LF sum = 0.0f;
  for (vf_int i = 0; i < n; ++i) sum += VF_L(max)(x[i], (VF_LF)0.0f);
  const VF_LI some = sum > 0.0f;
  if (!VF_LANY(some)) return;
  for (vf_int i = 0; i < n; ++i) w[i] = VF_LSEL(w[i], VF_L(max)(x[i], (VF_LF)0.0f) / sum, some);
}
