/* Portability macros: lets the same C-subset code compile as OpenCL C 1.2 (kernels) and as
   C++17 (the scalar references the tests compare against). */
#ifndef VOXFUSE_PORTABLE_H
#define VOXFUSE_PORTABLE_H

#ifdef __OPENCL_VERSION__
/* PoCL left plain `inline` helpers as calls (structs passed through memory, 2x slower). */
#define VF_FN static inline __attribute__((always_inline))
#define VF_GLOBAL __global
#define VF_CONSTANT __constant
typedef int vf_int;
typedef uint vf_uint;
#define vf_floor floor
#define vf_sqrt native_sqrt
#define vf_fabs fabs
#define vf_exp2 native_exp2
#define vf_log2 native_log2
#else
#include <cmath>
#include <cstdint>
#define VF_FN inline
#define VF_GLOBAL
#define VF_CONSTANT
typedef int32_t vf_int;
typedef uint32_t vf_uint;
#define vf_floor std::floor
#define vf_sqrt std::sqrt
#define vf_fabs std::fabs
#define vf_exp2 std::exp2
#define vf_log2 std::log2
#endif

/* Plain compare-and-select: fmin/fmax are library calls with NaN rules on both compilers
   (PLT calls in the C++ reference), which showed up at the top of the ray caster's profile. */
VF_FN float vf_min(float a, float b) {
  return a < b ? a : b;
}
VF_FN float vf_max(float a, float b) {
  return a > b ? a : b;
}

VF_FN float vf_clamp01(float v) {
  return vf_min(vf_max(v, 0.0f), 1.0f);
}

/* x^y for x >= 0 through exp2 and log2: PoCL's pow is a slow library call on the CPU. */
VF_FN float vf_powf(float x, float y) {
  return x > 0.0f ? vf_exp2(y * vf_log2(x)) : 0.0f;
}

#endif
