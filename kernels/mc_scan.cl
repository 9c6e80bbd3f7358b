/* Marching cubes, step 2 of 3: the exclusive prefix sum of the per-block (vertex, triangle)
   totals, in place, by one work group; sums[n] receives the grand totals. Each item scans a
   contiguous run of blocks serially, and the runs are offset after one barrier (PoCL pays
   for every barrier, so a tree of log2(n) barriers would be slower here). */
#ifndef VF_MC_SCAN_GROUP
#define VF_MC_SCAN_GROUP 256
#endif

__kernel __attribute__((reqd_work_group_size(VF_MC_SCAN_GROUP, 1, 1))) void mc_scan_blocks(
    __global uint2* sums, const uint n) {
  __local uint2 part[VF_MC_SCAN_GROUP];
  const uint lid = get_local_id(0);
  const uint per = (n + VF_MC_SCAN_GROUP - 1) / VF_MC_SCAN_GROUP;
  const uint begin = min(lid * per, n), end = min(begin + per, n);

  /* This item's run total. */
  uint2 s = (uint2)(0u, 0u);
  for (uint i = begin; i < end; ++i) s += sums[i];
  part[lid] = s;
  barrier(CLK_LOCAL_MEM_FENCE);

  /* Its offset: the totals of the runs before it (a short serial sum, no more barriers). */
  uint2 off = (uint2)(0u, 0u);
  for (uint i = 0; i < lid; ++i) off += part[i];

  /* Rewrite the run as exclusive offsets; the last item also stores the grand total. */
  for (uint i = begin; i < end; ++i) {
    const uint2 v = sums[i];
    sums[i] = off;
    off += v;
  }
  if (lid == VF_MC_SCAN_GROUP - 1) sums[n] = off;
}
