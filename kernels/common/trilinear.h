/* Trilinear sampling of a scalar float volume (x fastest), clamped to the edge voxels.
   Coordinates are in voxel units with voxel centres at integers. */
#ifndef VOXFUSE_TRILINEAR_H
#define VOXFUSE_TRILINEAR_H

#include "portable.h"

VF_FN vf_int vf_clampi(vf_int v, vf_int lo, vf_int hi) {
  return v < lo ? lo : (v > hi ? hi : v);
}

VF_FN float vf_trilinear(const VF_GLOBAL float* vol, vf_int nx, vf_int ny, vf_int nz, float x,
                         float y, float z) {
  x = vf_min(vf_max(x, 0.0f), (float)(nx - 1));
  y = vf_min(vf_max(y, 0.0f), (float)(ny - 1));
  z = vf_min(vf_max(z, 0.0f), (float)(nz - 1));
  const vf_int x0 = vf_clampi((vf_int)vf_floor(x), 0, nx - 1);
  const vf_int y0 = vf_clampi((vf_int)vf_floor(y), 0, ny - 1);
  const vf_int z0 = vf_clampi((vf_int)vf_floor(z), 0, nz - 1);
  const vf_int x1 = vf_clampi(x0 + 1, 0, nx - 1);
  const vf_int y1 = vf_clampi(y0 + 1, 0, ny - 1);
  const vf_int z1 = vf_clampi(z0 + 1, 0, nz - 1);
  const float fx = x - (float)x0, fy = y - (float)y0, fz = z - (float)z0;
  const long sy = (long)nx, sz = (long)nx * (long)ny;
  const float c00 = vol[x0 + y0 * sy + z0 * sz] * (1.0f - fx) + vol[x1 + y0 * sy + z0 * sz] * fx;
  const float c10 = vol[x0 + y1 * sy + z0 * sz] * (1.0f - fx) + vol[x1 + y1 * sy + z0 * sz] * fx;
  const float c01 = vol[x0 + y0 * sy + z1 * sz] * (1.0f - fx) + vol[x1 + y0 * sy + z1 * sz] * fx;
  const float c11 = vol[x0 + y1 * sy + z1 * sz] * (1.0f - fx) + vol[x1 + y1 * sy + z1 * sz] * fx;
  const float c0 = c00 * (1.0f - fy) + c10 * fy;
  const float c1 = c01 * (1.0f - fy) + c11 * fy;
  return c0 * (1.0f - fz) + c1 * fz;
}

#endif
