/* Flying-edges marching cubes (kernels/common/flying_edges.h), one work item per x-row:
   fe_bits packs each padded sample row into inside bits, fe_counts counts each cell row's
   vertices and triangles, mc_scan_rows (mc_scan.cl) turns the counts into row offsets, and
   fe_emit writes each row's vertices and triangles at them. Rows, not voxels, per item: on a
   CPU device a work item walks a whole row with word-wide bit operations and skips empty
   words, and the passes touch the volume once plus the voxels beside the surface. */
#include "common/flying_edges.h"

/* nonfinite[0] becomes 1 when the volume holds a NaN or inf (the host then reruns on a copy
   with those values below iso). */
__kernel void fe_bits(__global const float* vol, __constant McParams* params, __global uint* bits,
                      __global volatile int* nonfinite) {
  const McParams p = *params;
  const uint row = get_global_id(0), sy = (uint)p.cells[1] + 1u;
  if (row >= sy * ((uint)p.cells[2] + 1u)) return;
  if (vf_fe_row_bits(vol, &p, (int)(row % sy), (int)(row / sy), bits + (size_t)row * p.row_words))
    atomic_or(nonfinite, 1);
}

__kernel void fe_counts(__constant McParams* params, __global const uint* bits,
                        __global uint* counts) {
  const McParams p = *params;
  const uint row = get_global_id(0);
  if (row >= p.rows) return;
  uint c[4];
  vf_fe_row_counts(bits, &p, (int)(row % (uint)p.cells[1]), (int)(row / (uint)p.cells[1]), c);
  vstore4((uint4)(c[0], c[1], c[2], c[3]), row, counts);
}

__kernel void fe_emit(__global const float* vol, __constant McParams* params,
                      __global const uint* bits, __global const uint* offsets,
                      __global float* positions, __global float* normals, __global uint* indices) {
  const McParams p = *params;
  const uint row = get_global_id(0);
  if (row >= p.rows) return;
  const int Y = (int)(row % (uint)p.cells[1]), Z = (int)(row / (uint)p.cells[1]);
  uint base[4], nb[5];
  if (vf_fe_row_bases(offsets, &p, Y, Z, base, nb))
    vf_fe_row_emit(vol, bits, &p, Y, Z, base, nb, positions, normals, indices);
}
