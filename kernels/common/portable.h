/* Portability macros: lets the same C-subset code compile as OpenCL C 1.2 (kernels) and as
   C++17 (the scalar references the tests compare against). */
#ifndef VOXFUSE_PORTABLE_H
#define VOXFUSE_PORTABLE_H

#ifdef __OPENCL_VERSION__
/* Always inlined (PoCL left plain `inline` helpers as calls, structs passed through memory,
   2x slower), and loops over channels / classes fully unrolled, so per-voxel terms stay in
   registers. */
#define VF_FN static inline __attribute__((always_inline))
/* A rare path kept out of line, so the compiler does not merge it into the common one (it
   would turn the common path's plain loads into loads of selected addresses). */
#define VF_FN_COLD static __attribute__((noinline))
#define VF_UNROLL _Pragma("unroll")
#define VF_GLOBAL __global
#define VF_CONSTANT __constant
typedef int vf_int;
typedef uint vf_uint;
#define vf_log log
#define vf_exp exp
#define vf_sqrt native_sqrt
#define vf_rsqrt native_rsqrt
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
#define VF_FN_COLD inline
#define VF_UNROLL
#define VF_GLOBAL
#define VF_CONSTANT
typedef int32_t vf_int;
typedef uint32_t vf_uint;
#define vf_log std::log
#define vf_exp std::exp
#define vf_sqrt std::sqrt
#define vf_rsqrt(x) (1.0f / std::sqrt(x))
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

/* The one-lane instance of the lane-generic helpers (common/lane_ops.h): vf_min, vf_max,
   vf_clamp01, vf_floor, vf_fast_log2, vf_fast_exp2, vf_correct_alpha, vf_inverse,
   vf_clip_axis, vf_clip_range. */
/* The lane macros, the code over them, their end: in this order. */
/* clang-format off */
#include "lane_one.h"
#include "lane_ops.h"
#include "lane_end.h"
/* clang-format on */

/* x^y for x >= 0: PoCL's pow is a slow library call on the CPU. */
VF_FN float vf_powf(float x, float y) {
  return x > 0.0f ? vf_fast_exp2(y * vf_fast_log2(x)) : 0.0f;
}

#endif
