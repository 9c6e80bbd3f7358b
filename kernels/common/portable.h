/* Portability macros: lets the same C-subset code compile as OpenCL C 1.2 (kernels) and as
   C++17 (the scalar references the tests compare against). */
#ifndef VOXFUSE_PORTABLE_H
#define VOXFUSE_PORTABLE_H

#ifdef __OPENCL_VERSION__
/* Always inlined, and loops over channels / classes fully unrolled, so the per-voxel terms
   stay in registers. */
#define VF_FN static inline __attribute__((always_inline))
#define VF_UNROLL _Pragma("unroll")
#define VF_GLOBAL __global
#define VF_CONSTANT __constant
typedef int vf_int;
typedef uint vf_uint;
#define vf_floor floor
#define vf_log log
#define vf_exp exp
#define vf_min fmin
#define vf_max fmax
#define vf_sqrt sqrt
#define vf_fabs fabs
#else
#include <cmath>
#include <cstdint>
#define VF_FN inline
#define VF_UNROLL
#define VF_GLOBAL
#define VF_CONSTANT
typedef int32_t vf_int;
typedef uint32_t vf_uint;
#define vf_floor std::floor
#define vf_log std::log
#define vf_exp std::exp
#define vf_min std::fmin
#define vf_max std::fmax
#define vf_sqrt std::sqrt
#define vf_fabs std::fabs
#endif

VF_FN float vf_clamp01(float v) {
  return vf_min(vf_max(v, 0.0f), 1.0f);
}

#endif
