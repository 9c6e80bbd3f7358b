/* The packet kernel's memory access (kernels/raycast_packet.cl): each lane's loads at that
   lane's own index, of voxel pairs, occupancy bytes and gradient rows, and the trilinear
   value of a volume at each lane's corner. */
#ifndef VOXFUSE_PACKET_GATHER_H
#define VOXFUSE_PACKET_GATHER_H

#include "lanes.h"

/* Gathers: LLVM turns a vector built from loads into vgatherdps, which was slower here than
   loads of pairs into private memory and shuffles. */
typedef union {
  float2 lane[VF_PACKET];
  float16 row[VF_PACKET / 8];
} VfLanes2;
/* Each lane's pair b[i], b[i + 1] (lo, hi). vload2 needs only the floats' alignment. */
VF_FN void vfp_gather2(const __global float* b, vint i, vfloat* lo, vfloat* hi) {
  VfLanes2 u;
#define VF_LD(k, c) u.lane[k] = vload2(0, b + i.c)
  VF_LD(0, s0);
  VF_LD(1, s1);
  VF_LD(2, s2);
  VF_LD(3, s3);
  VF_LD(4, s4);
  VF_LD(5, s5);
  VF_LD(6, s6);
  VF_LD(7, s7);
#if VF_PACKET == 16
  VF_LD(8, s8);
  VF_LD(9, s9);
  VF_LD(10, sa);
  VF_LD(11, sb);
  VF_LD(12, sc);
  VF_LD(13, sd);
  VF_LD(14, se);
  VF_LD(15, sf);
  *lo = (vfloat)(u.row[0].even, u.row[1].even);
  *hi = (vfloat)(u.row[0].odd, u.row[1].odd);
#else
  *lo = u.row[0].even;
  *hi = u.row[0].odd;
#endif
#undef VF_LD
}
VF_FN vint vfp_gather_occ(const __global uchar* b, vint i) {
#define VF_LD(k) (int)b[k]
  return (vint)(VF_LANES(VF_LD, i));
#undef VF_LD
}

/* vf_lerp of the volume vol at each lane's lower corner `at` (y and z steps sy, sz) with
   weights fx, fy, fz: the same blends in the same order. */
VF_FN vfloat vfp_trilinear(const __global float* vol, vint at, int sy, int sz, vfloat fx, vfloat fy,
                           vfloat fz) {
  vfloat v000, v100, v010, v110, v001, v101, v011, v111;
  vfp_gather2(vol, at, &v000, &v100);
  vfp_gather2(vol, at + sy, &v010, &v110);
  vfp_gather2(vol, at + sz, &v001, &v101);
  vfp_gather2(vol, at + sz + sy, &v011, &v111);
  const vfloat c00 = v000 + fx * (v100 - v000), c10 = v010 + fx * (v110 - v010);
  const vfloat c01 = v001 + fx * (v101 - v001), c11 = v011 + fx * (v111 - v011);
  const vfloat c0 = c00 + fy * (c10 - c00), c1 = c01 + fy * (c11 - c01);
  return c0 + fz * (c1 - c0);
}

/* The gradient (gx, gy, gz) of every lane, trilinear from the float4 volume with vf_lerp4's
   blends (y and z first, on both x corners at once): a row's two corners are one 32-byte
   load. Lane by lane (every lane's corner index is a valid voxel; the caller masks the
   lanes it does not use), through private memory into three vectors. 32-bit gathers of
   half pairs, a plane per component, were slower (65.7 against 54.8 ms a frame), and half4
   rows were no faster than float4 rows. */
VF_FN float4 vfp_lerp4_rows(const __global float* grads, int at, int sy, int sz, float fx, float fy,
                            float fz) {
  const __global float* b = grads + (long)at * 4;
  const float8 r00 = vload8(0, b), r10 = vload8(0, b + sy * 4);
  const float8 r01 = vload8(0, b + sz * 4), r11 = vload8(0, b + (sz + sy) * 4);
  const float8 c = mix(mix(r00, r10, fy), mix(r01, r11, fy), fz);
  return mix(c.lo, c.hi, fx);
}
/* The lanes' float4 results to three vectors: through private memory, then shuffles. Only
   the lanes in `vis` read (the others get 0): a branch per lane was 4% faster on SRI24 T1
   than reading all 16 (45.0 against 47.0 ms, alternating runs). */
typedef union {
  float4 lane[VF_PACKET];
  float16 row[VF_PACKET / 4];
} VfLanes4;
VF_FN void vfp_gradients(const __global float* grads, const long* base, vint vol, vint at, vint sy,
                         vint sz, vfloat fx, vfloat fy, vfloat fz, vfloat* gx, vfloat* gy,
                         vfloat* gz, vfloat* gm, vint vis) {
  VfLanes4 u;
  /* lane k reads gradient volume vol.k, at float offset base[vol.k] of grads */
#define VF_G(k, c)                                                                            \
  u.lane[k] = vis.c ? vfp_lerp4_rows(grads + base[vol.c], at.c, sy.c, sz.c, fx.c, fy.c, fz.c) \
                    : (float4)(0.0f)
  VF_G(0, s0);
  VF_G(1, s1);
  VF_G(2, s2);
  VF_G(3, s3);
  VF_G(4, s4);
  VF_G(5, s5);
  VF_G(6, s6);
  VF_G(7, s7);
#if VF_PACKET == 16
  VF_G(8, s8);
  VF_G(9, s9);
  VF_G(10, sa);
  VF_G(11, sb);
  VF_G(12, sc);
  VF_G(13, sd);
  VF_G(14, se);
  VF_G(15, sf);
#endif
#undef VF_G
  const float16 r0 = u.row[0], r1 = u.row[1];
#if VF_PACKET == 16
  const float16 r2 = u.row[2], r3 = u.row[3];
  *gx = (vfloat)(r0.s048c, r1.s048c, r2.s048c, r3.s048c);
  *gy = (vfloat)(r0.s159d, r1.s159d, r2.s159d, r3.s159d);
  *gz = (vfloat)(r0.s26ae, r1.s26ae, r2.s26ae, r3.s26ae);
  *gm = (vfloat)(r0.s37bf, r1.s37bf, r2.s37bf, r3.s37bf);
#else
  *gx = (vfloat)(r0.s048c, r1.s048c);
  *gy = (vfloat)(r0.s159d, r1.s159d);
  *gz = (vfloat)(r0.s26ae, r1.s26ae);
  *gm = (vfloat)(r0.s37bf, r1.s37bf);
#endif
}

#endif
