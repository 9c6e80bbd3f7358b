/* Marching cubes, step 1 of 3: cell classification. mc_inside marks the inside samples of the
   padded grid, mc_cells gives each cell its case index from them (one work item per sample
   or cell over exact 3D ranges); mc_block_sums then totals the vertices (crossings on owned
   edges) and triangles of each block of VF_MC_GROUP x VF_MC_CHUNK cells, which
   mc_scan_blocks turns into offsets. */
#include "common/mc_shared.h"
#include "common/mc_tables.h"

#ifndef VF_MC_GROUP
#define VF_MC_GROUP 64
#endif
#ifndef VF_MC_CHUNK
#define VF_MC_CHUNK 16
#endif

__kernel void mc_inside(__global const float* vol, __constant McParams* params,
                        __global uchar* inside) {
  const int X = get_global_id(0), Y = get_global_id(1), Z = get_global_id(2);
  const int sx = params->cells[0] + 1, sy = params->cells[1] + 1;
  inside[X + sx * ((long)Y + sy * Z)] =
      vf_mc_inside(vol, params->dims[0], params->dims[1], params->dims[2], params->iso,
                   params->outside, X, Y, Z);
}

__kernel void mc_cells(__constant McParams* params, __global const uchar* inside,
                       __global uchar* cases) {
  const int X = get_global_id(0), Y = get_global_id(1), Z = get_global_id(2);
  const int cx = params->cells[0], cy = params->cells[1];
  cases[X + cx * ((long)Y + cy * Z)] = (uchar)vf_mc_case_of(inside, cx, cy, X, Y, Z);
}

__kernel __attribute__((reqd_work_group_size(VF_MC_GROUP, 1, 1))) void mc_block_sums(
    __constant McParams* params, __global const uchar* cases, __global uint2* block_sums) {
  __local uint2 part[VF_MC_GROUP];
  const uint lid = get_local_id(0), group = get_group_id(0);
  const uint first = (group * VF_MC_GROUP + lid) * VF_MC_CHUNK;
  const uint last = min(first + VF_MC_CHUNK, params->cell_count);

  /* This item's chunk; no early return: every item reaches the barrier. */
  uint2 sum = (uint2)(0u, 0u);
  for (uint cell = first; cell < last; ++cell) {
    const int cs = cases[cell];
    sum += (uint2)((uint)vf_mc_vertex_count(cs), (uint)vf_mc_tri_count[cs]);
  }

  /* The block total: one barrier, then a serial sum by the first item. */
  part[lid] = sum;
  barrier(CLK_LOCAL_MEM_FENCE);
  if (lid == 0) {
    uint2 total = (uint2)(0u, 0u);
    for (uint i = 0; i < VF_MC_GROUP; ++i) total += part[i];
    block_sums[group] = total;
  }
}
