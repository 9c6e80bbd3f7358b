/* Portability macros: lets the same C-subset code compile as OpenCL C 1.2 (kernels) and as
   C++17 (the scalar references the tests compare against). */
#ifndef VOXFUSE_PORTABLE_H
#define VOXFUSE_PORTABLE_H

#ifdef __OPENCL_VERSION__
/* Always inlined (PoCL left plain `inline` helpers as calls, structs passed through memory,
   2x slower), and loops over channels / classes fully unrolled, so per-voxel terms stay in
   registers. */
#define VF_FN static inline __attribute__((always_inline))
#define VF_UNROLL _Pragma("unroll")
#define VF_GLOBAL __global
#define VF_CONSTANT __constant
typedef int vf_int;
typedef uint vf_uint;
#define vf_log log
#define vf_exp exp
#define vf_sqrt native_sqrt
#define vf_fabs fabs
#define vf_exp2 native_exp2
#define vf_log2 native_log2
#define vf_as_int as_int
#define vf_as_float as_float
#define vf_isnan isnan
#else
#include <cmath>
#include <cstdint>
#define VF_FN inline
#define VF_UNROLL
#define VF_GLOBAL
#define VF_CONSTANT
typedef int32_t vf_int;
typedef uint32_t vf_uint;
#define vf_log std::log
#define vf_exp std::exp
#define vf_sqrt std::sqrt
#define vf_fabs std::fabs
#define vf_exp2 std::exp2
#define vf_log2 std::log2
#define vf_isnan std::isnan
#include <cstring>
inline int32_t vf_as_int(float f) {
  int32_t i;
  std::memcpy(&i, &f, 4);
  return i;
}
inline float vf_as_float(int32_t i) {
  float f;
  std::memcpy(&f, &i, 4);
  return f;
}
#endif

/* Plain compare-and-select: fmin/fmax are library calls with NaN rules on both compilers
   (PLT calls in the C++ reference), which showed up at the top of the ray caster's profile. */
VF_FN float vf_min(float a, float b) {
  return a < b ? a : b;
}
VF_FN float vf_max(float a, float b) {
  return a > b ? a : b;
}

/* floor for |x| < 2^31 (voxel, brick and table coordinates): truncate, then step down for
   negative non-integers. Branch-free on both compilers; PoCL's floor was a library sequence
   with three range branches, called several times per ray-casting sample. */
VF_FN float vf_floor(float x) {
  const float t = (float)(vf_int)x;
  return t > x ? t - 1.0f : t;
}

VF_FN float vf_clamp01(float v) {
  return vf_min(vf_max(v, 0.0f), 1.0f);
}

/* log2 and exp2 from the float's bits and a least-squares polynomial (|error| < 6e-6 for
   log2 of normal x, < 3e-7 relative for exp2 on [-126, 0]): both compilers' exp2/log2 are
   library calls, and they took ~40% of an unshaded sample on PoCL. Same code both sides. */
VF_FN float vf_fast_log2(float x) {
  const vf_int bits = vf_as_int(x);
  const float e = (float)(((bits >> 23) & 255) - 127);
  const float m = vf_as_float((bits & 0x007fffff) | 0x3f800000) - 1.0f; /* [0, 1) */
  const float p =
      1.4426932f +
      m * (-0.72116221f +
           m * (0.47770163f +
                m * (-0.33923252f + m * (0.21556228f + m * (-0.096044578f + m * 0.020483472f)))));
  return e + m * p; /* log2(1 + m) = m p(m) */
}
VF_FN float vf_fast_exp2(float y) {
  y = vf_max(y, -126.0f);
  const float fi = vf_floor(y), f = y - fi; /* f in [0, 1) */
  const float p =
      0.9999999f +
      f * (0.69315462f +
           f * (0.24014079f + f * (0.055863258f + f * (0.0089462249f + f * 0.0018951086f))));
  return p * vf_as_float(((vf_int)fi + 127) << 23);
}

/* x^y for x >= 0: PoCL's pow is a slow library call on the CPU. */
VF_FN float vf_powf(float x, float y) {
  return x > 0.0f ? vf_fast_exp2(y * vf_fast_log2(x)) : 0.0f;
}

#endif
