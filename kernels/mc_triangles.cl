/* Marching cubes, step 3 of 3: output. With the block offsets from mc_scan_blocks, each work
   group recomputes its items' offsets (one barrier) and each item walks its chunk of cells
   in order, so vertices and triangles come out in cell order, identical to the scalar
   reference. mc_vertices places the shared edge vertices and records each cell's first
   vertex; mc_triangles then indexes them. */
#include "common/mc_shared.h"
#include "common/mc_tables.h"

#ifndef VF_MC_GROUP
#define VF_MC_GROUP 64
#endif
#ifndef VF_MC_CHUNK
#define VF_MC_CHUNK 16
#endif

/* Exclusive prefix of `mine` over the items of the group (part: VF_MC_GROUP local uints). */
inline uint mc_group_prefix(uint mine, __local uint* part) {
  const uint lid = get_local_id(0);
  part[lid] = mine;
  barrier(CLK_LOCAL_MEM_FENCE);
  uint off = 0;
  for (uint i = 0; i < lid; ++i) off += part[i];
  return off;
}

__kernel __attribute__((reqd_work_group_size(VF_MC_GROUP, 1, 1))) void mc_vertices(
    __global const float* vol, __constant McParams* params, __global const uchar* cases,
    __global const uint2* block_offsets, __global uint* vbase, __global float* positions,
    __global float* normals) {
  __local uint part[VF_MC_GROUP];
  const McParams p = *params;
  const uint first = (get_group_id(0) * VF_MC_GROUP + get_local_id(0)) * VF_MC_CHUNK;
  const uint last = min(first + VF_MC_CHUNK, p.cell_count);

  /* This item's first vertex. */
  uint count = 0;
  for (uint cell = first; cell < last; ++cell) count += (uint)vf_mc_vertex_count(cases[cell]);
  uint next = block_offsets[get_group_id(0)].x + mc_group_prefix(count, part);

  /* Place the vertices of the owned edges, in cell order then axis order. */
  for (uint cell = first; cell < last; ++cell) {
    const int cs = cases[cell];
    vbase[cell] = next;
    if (vf_mc_vertex_count(cs) == 0) continue;
    int xyz[3];
    vf_mc_cell_coords(&p, cell, xyz);
    for (int a = 0; a < 3; ++a) {
      if (!vf_mc_owned_crossing(cs, a)) continue;
      float pos[3], nrm[3];
      vf_mc_vertex(vol, &p, xyz, a, pos, nrm);
      vstore3((float3)(pos[0], pos[1], pos[2]), next, positions);
      vstore3((float3)(nrm[0], nrm[1], nrm[2]), next, normals);
      ++next;
    }
  }
}

__kernel __attribute__((reqd_work_group_size(VF_MC_GROUP, 1, 1))) void mc_triangles(
    __constant McParams* params, __global const uchar* cases, __global const uint2* block_offsets,
    __global const uint* vbase, __global uint* indices) {
  __local uint part[VF_MC_GROUP];
  const McParams p = *params;
  const uint first = (get_group_id(0) * VF_MC_GROUP + get_local_id(0)) * VF_MC_CHUNK;
  const uint last = min(first + VF_MC_CHUNK, p.cell_count);

  /* This item's first triangle. */
  uint count = 0;
  for (uint cell = first; cell < last; ++cell) count += vf_mc_tri_count[cases[cell]];
  uint next = block_offsets[get_group_id(0)].y + mc_group_prefix(count, part);

  /* Emit each cell's triangles in table order. */
  for (uint cell = first; cell < last; ++cell) {
    const int cs = cases[cell];
    for (int t = 0; t < vf_mc_tri_count[cs]; ++t) {
      uint tri[3];
      vf_mc_triangle(cases, vbase, &p, cell, cs, t, tri);
      vstore3((uint3)(tri[0], tri[1], tri[2]), next++, indices);
    }
  }
}
