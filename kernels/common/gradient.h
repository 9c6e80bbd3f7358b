/* Precomputed per-voxel inputs of the ray caster, shared by kernels/raycast_prep.cl and the
   reference: the first paper's density volume D = sum_k alpha_k p_k (Eq. 4) and the 3D Sobel
   gradient of a scalar volume in world units (Eq. 5), stored as (gx, gy, gz, |G|). */
#ifndef VOXFUSE_GRADIENT_H
#define VOXFUSE_GRADIENT_H

#include "raycast_shared.h"
#include "trilinear.h"

/* D at voxel i over the active material slots (Eq. 4). */
VF_FN float vf_density_at(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                          long nvox, long i) {
  float d = 0.0f;
  for (vf_int k = 0; k < p->props; ++k) d += p->material[k][3] * props[p->active[k] * nvox + i];
  return d;
}

/* 3D Sobel at voxel (x, y, z): the central difference along each axis smoothed by
   (1, 2, 1) x (1, 2, 1) across it, divided by 32 so a linear field a*x gives exactly a;
   indices clamp at the border. Then G_world = A^-T G_index (anisotropic spacing, rotation). */
VF_FN void vf_sobel_at(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* vol, vf_int x,
                       vf_int y, vf_int z, float* out4) {
  const vf_int nx = p->dims[0], ny = p->dims[1], nz = p->dims[2];
  float gx = 0.0f, gy = 0.0f, gz = 0.0f;
  for (vf_int dz = -1; dz <= 1; ++dz) {
    const vf_int zz = vf_clampi(z + dz, 0, nz - 1);
    const float wz = dz == 0 ? 2.0f : 1.0f;
    for (vf_int dy = -1; dy <= 1; ++dy) {
      const vf_int yy = vf_clampi(y + dy, 0, ny - 1);
      const float wy = dy == 0 ? 2.0f : 1.0f;
      for (vf_int dx = -1; dx <= 1; ++dx) {
        const vf_int xx = vf_clampi(x + dx, 0, nx - 1);
        const float wx = dx == 0 ? 2.0f : 1.0f;
        const float v = vol[xx + (long)nx * (yy + (long)ny * zz)];
        gx += (float)dx * wy * wz * v;
        gy += (float)dy * wx * wz * v;
        gz += (float)dz * wx * wy * v;
      }
    }
  }
  const VfVec3 gi = vf_vec3(gx / 32.0f, gy / 32.0f, gz / 32.0f);
  const VfVec3 gw = vf_xform(p->g2w, gi, 0.0f);
  out4[0] = gw.x;
  out4[1] = gw.y;
  out4[2] = gw.z;
  out4[3] = vf_length(gw);
}

#endif
