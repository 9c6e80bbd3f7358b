/* The packet kernel's lanes (kernels/raycast_packet.cl): VF_PACKET rays per work item as
   floatN / intN, lane-wise access, the tile of pixels a packet covers, and the packet
   instance of the lane-generic helpers (common/lane_ops.h: vfp_min, vfp_floor,
   vfp_fast_exp2, vfp_correct_alpha, vfp_clip_range, ...), the same code the one-ray kernel
   and the C++ references run with one lane. */
#ifndef VOXFUSE_LANES_H
#define VOXFUSE_LANES_H

#include "portable.h"

#define VF_CAT2(a, b) a##b
#define VF_CAT(a, b) VF_CAT2(a, b)
typedef VF_CAT(float, VF_PACKET) vfloat;
typedef VF_CAT(int, VF_PACKET) vint;
#define vf_cvt_f VF_CAT(convert_float, VF_PACKET)
#define vf_cvt_i VF_CAT(convert_int, VF_PACKET) /* rounds toward zero, as a C cast does */
#define vf_as_f VF_CAT(as_float, VF_PACKET)
#define vf_as_i VF_CAT(as_int, VF_PACKET)
#if VF_PACKET == 16
#define VF_TILE_W 4
#define VF_TILE_H 4
#define VF_LANES(F, i)                                                                      \
  F(i.s0), F(i.s1), F(i.s2), F(i.s3), F(i.s4), F(i.s5), F(i.s6), F(i.s7), F(i.s8), F(i.s9), \
      F(i.sa), F(i.sb), F(i.sc), F(i.sd), F(i.se), F(i.sf)
#elif VF_PACKET == 8
#define VF_TILE_W 4
#define VF_TILE_H 2
#define VF_LANES(F, i) F(i.s0), F(i.s1), F(i.s2), F(i.s3), F(i.s4), F(i.s5), F(i.s6), F(i.s7)
#else
#error "VF_PACKET: 16 or 8 rays per work item"
#endif
/* Lane-wise access for the per-ray setup, the gradient fetch and the output. */
typedef union {
  vfloat v;
  float s[VF_PACKET];
} VfLanesF;
typedef union {
  vint v;
  int s[VF_PACKET];
} VfLanesI;

/* Whether some lane of a mask (0 or -1 per lane) is set: halving ORs. PoCL's any() tests
   the lanes one by one, a branch each, and took a tenth of the loop. */
VF_FN int vfp_any(vint m) {
#if VF_PACKET == 16
  const int8 h = m.lo | m.hi;
#else
  const int8 h = m;
#endif
  const int4 q = h.lo | h.hi;
  const int2 d = q.lo | q.hi;
  return (d.x | d.y) != 0;
}

/* The lane macros, the code over them, their end: in this order. */
/* clang-format off */
#include "lane_packet.h"
#include "lane_ops.h"
#include "lane_end.h"
/* clang-format on */

#endif
