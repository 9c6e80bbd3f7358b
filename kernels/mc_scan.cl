/* Flying edges, the prefix sum: counts holds each cell row's (x-, y-, z-edge vertices,
   triangles) (fe_counts); offsets[row] receives the row's first x-, y- and z-edge vertex and
   first triangle, and offsets[n] the totals (vertices, an overflow flag, 0, triangles). One
   work group: each item scans a contiguous run of rows serially, and the runs are offset
   after one barrier (PoCL pays for every barrier, so a tree of log2(n) barriers would be
   slower here). */
#ifndef VF_MC_SCAN_GROUP
#define VF_MC_SCAN_GROUP 256
#endif

__kernel __attribute__((reqd_work_group_size(VF_MC_SCAN_GROUP, 1, 1))) void mc_scan_rows(
    __global const uint4* counts, __global uint4* offsets, const uint n) {
  __local uint4 part[VF_MC_SCAN_GROUP];
  const uint lid = get_local_id(0);
  const uint per = (n + VF_MC_SCAN_GROUP - 1) / VF_MC_SCAN_GROUP;
  const uint begin = min(lid * per, n), end = min(begin + per, n);

  /* This item's run total (vertices, overflow, -, triangles); 32-bit sums that wrap set the
     overflow flag, so the host refuses a mesh too large for 32-bit indices. */
  uint4 s = (uint4)(0u, 0u, 0u, 0u);
  for (uint i = begin; i < end; ++i) {
    const uint4 c = counts[i];
    const uint v = s.x + c.x + c.y + c.z, t = s.w + c.w;
    s.y |= (v < s.x || t < s.w) ? 1u : 0u;
    s.x = v;
    s.w = t;
  }
  part[lid] = s;
  barrier(CLK_LOCAL_MEM_FENCE);

  /* Its offset: the totals of the runs before it (a short serial sum, no more barriers). */
  uint4 off = (uint4)(0u, 0u, 0u, 0u);
  for (uint i = 0; i < lid; ++i) {
    const uint v = off.x + part[i].x, t = off.w + part[i].w;
    off.y |= part[i].y | ((v < off.x || t < off.w) ? 1u : 0u);
    off.x = v;
    off.w = t;
  }

  /* Rewrite the run as exclusive offsets; the last item also stores the totals. */
  const uint4 start = off;
  for (uint i = begin; i < end; ++i) {
    const uint4 c = counts[i];
    offsets[i] = (uint4)(off.x, off.x + c.x, off.x + c.x + c.y, off.w);
    off.x += c.x + c.y + c.z;
    off.w += c.w;
  }
  if (lid == VF_MC_SCAN_GROUP - 1) {
    const uint wrapped = start.y | s.y | (off.x < start.x ? 1u : 0u) | (off.w < start.w ? 1u : 0u);
    offsets[n] = (uint4)(off.x, wrapped, 0u, off.w);
  }
}
