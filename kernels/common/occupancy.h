/* Empty-space skipping: the volume is cut into bricks of p->brick voxels a side, each marked
   occupied or empty for the current transfer functions (host/render/raycast/occupancy.cpp). A
   sample in an empty brick is exactly transparent, so a ray jumps to the brick's exit and
   resumes on the same sample grid: the image is the same as without skipping. */
#ifndef VOXFUSE_OCCUPANCY_H
#define VOXFUSE_OCCUPANCY_H

#include "raycast_shared.h"
#include "trilinear.h"

/* Index of the brick holding voxel position pos (clamped into the grid). */
VF_FN long vf_brick_index(VF_CONSTANT const RaycastParams* p, VfVec3 pos) {
  /* A product by the reciprocal (hoisted) may land a boundary sample in the brick before its
     own; the ranges' two-voxel apron on that side keeps that brick occupied then. */
  const float ib = 1.0f / (float)p->brick;
  const vf_int bx = vf_clampi((vf_int)vf_floor(pos.x * ib), 0, p->bdims[0] - 1);
  const vf_int by = vf_clampi((vf_int)vf_floor(pos.y * ib), 0, p->bdims[1] - 1);
  const vf_int bz = vf_clampi((vf_int)vf_floor(pos.z * ib), 0, p->bdims[2] - 1);
  return bx + (long)p->bdims[0] * (by + (long)p->bdims[1] * bz);
}

/* Per-ray reciprocals of the direction (voxel space), 0 on an axis the ray runs parallel to. */
VF_FN VfVec3 vf_inverse_dir(VfVec3 d) {
  return vf_vec3(vf_inverse(d.x), vf_inverse(d.y), vf_inverse(d.z));
}

/* Ray parameter where o + t d leaves the brick holding pos (voxel space); inv is
   vf_inverse_dir(d), so a skip costs no division. A pos on a brick face may be taken for
   the brick before it: the exit is then pos itself and the caller steps on by one sample. */
VF_FN float vf_brick_exit(VF_CONSTANT const RaycastParams* p, VfVec3 o, VfVec3 inv, VfVec3 pos) {
  const float b = (float)p->brick, ib = 1.0f / b;
  const float pp[3] = {pos.x, pos.y, pos.z}, oo[3] = {o.x, o.y, o.z}, ii[3] = {inv.x, inv.y, inv.z};
  float t = 3.0e38f;
  for (vf_int a = 0; a < 3; ++a) {
    if (ii[a] == 0.0f) continue;
    const float lo = vf_floor(pp[a] * ib) * b;
    const float edge = ii[a] > 0.0f ? lo + b : lo;
    t = vf_min(t, (edge - oo[a]) * ii[a]);
  }
  return t;
}

/* The segments [*first, *last) of a ray (entry t0, segments of dt) whose middles may lie in
   the occupied box; the ones outside are transparent. Returns 0 when the ray misses it. */
VF_FN vf_int vf_occupied_segments(VF_CONSTANT const RaycastParams* p, VfVec3 o, VfVec3 d, float t0,
                                  float dt, vf_int steps, vf_int* first, vf_int* last) {
  float lo[3], hi[3], a, b;
  for (vf_int k = 0; k < 3; ++k) lo[k] = p->occ_lo[k], hi[k] = p->occ_hi[k];
  if (!vf_clip_range(lo, hi, o.x, o.y, o.z, d.x, d.y, d.z, &a, &b)) return 0;
  *first = (vf_int)vf_max(vf_floor((a - t0) / dt - 0.5f), 0.0f);
  *last = (vf_int)vf_min(vf_floor((b - t0) / dt + 0.5f) + 2.0f, (float)steps);
  return *first < *last;
}

#endif
