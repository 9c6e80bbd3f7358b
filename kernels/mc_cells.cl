/* Marching cubes, step 1 of 3: cell classification. Each work item classifies a contiguous
   chunk of VF_MC_CHUNK cells of the padded grid (case index per cell) and counts their
   vertices (crossings on owned edges) and triangles; each work group writes its block's
   totals, which mc_scan_blocks turns into offsets. */
#include "common/mc_shared.h"
#include "common/mc_tables.h"

#ifndef VF_MC_GROUP
#define VF_MC_GROUP 64
#endif
#ifndef VF_MC_CHUNK
#define VF_MC_CHUNK 16
#endif

__kernel __attribute__((reqd_work_group_size(VF_MC_GROUP, 1, 1))) void mc_cells(
    __global const float* vol, __constant McParams* params, __global uchar* cases,
    __global uint2* block_sums) {
  __local uint2 part[VF_MC_GROUP];
  const McParams p = *params;
  const uint lid = get_local_id(0), group = get_group_id(0);
  const uint first = (group * VF_MC_GROUP + lid) * VF_MC_CHUNK;

  /* Classify this item's chunk; no early return: every item reaches the barrier. */
  uint2 sum = (uint2)(0u, 0u);
  for (uint i = 0; i < VF_MC_CHUNK; ++i) {
    const uint cell = first + i;
    if (cell >= p.cell_count) break;
    const int cs = vf_mc_case(vol, &p, cell);
    cases[cell] = (uchar)cs;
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
