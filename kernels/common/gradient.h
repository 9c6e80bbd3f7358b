/* Gradients for the ray caster, shared by kernels/raycast_prep.cl, kernels/raycast.cl and the
   reference: the first paper's density volume D = sum_k alpha_k p_k (Eq. 4), the norm
   |v| = sqrt(sum_k v_k^2) of several channels, and per voxel the 3D Sobel gradient (Eq. 5) or
   the forward, backward or central difference of a scalar volume in world units, stored as
   (gx, gy, gz, |G|); and the same gradients on the fly at any sample position, from
   trilinear samples one voxel apart (which equal the trilinear interpolation of the
   per-voxel ones: differences at whole-voxel offsets commute with the interpolation, and
   clamping the position clamps the indices alike). */
#ifndef VOXFUSE_GRADIENT_H
#define VOXFUSE_GRADIENT_H

#include "raycast_shared.h"
#include "trilinear.h"

/* A gradient whose stencil read a NaN voxel (non-finite input voxels are NaN on the device,
   and empty space) is 0: no direction, no NaN in the shading. */
VF_FN VfVec3 vf_finite_gradient(VfVec3 g) {
  return vf_isnan(g.x) || vf_isnan(g.y) || vf_isnan(g.z) ? vf_vec3(0.0f, 0.0f, 0.0f) : g;
}

/* D at voxel i over the active material slots (Eq. 4). */
VF_FN float vf_density_at(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                          long nvox, long i) {
  float d = 0.0f;
  for (vf_int k = 0; k < p->props; ++k) d += p->material[k][3] * props[p->active[k] * nvox + i];
  return d;
}

/* |v| at voxel i over the active slots (the gradient "of the norm" of a vector property). */
VF_FN float vf_norm_at(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props, long nvox,
                       long i) {
  float s = 0.0f;
  for (vf_int k = 0; k < p->props; ++k) {
    const float v = props[p->active[k] * nvox + i];
    s += v * v;
  }
  return vf_sqrt(s);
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
  const VfVec3 gw = vf_finite_gradient(vf_xform(p->g2w, gi, 0.0f));
  out4[0] = gw.x;
  out4[1] = gw.y;
  out4[2] = gw.z;
  out4[3] = vf_length(gw);
}

/* Voxel (x, y, z) of method VF_GRAD_*: Sobel as above, or along each axis
   central (f(i+1) - f(i-1)) / 2, forward f(i+1) - f(i), backward f(i) - f(i-1), indices
   clamped at the border; then to world units. */
VF_FN void vf_gradient_at(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* vol,
                          vf_int method, vf_int x, vf_int y, vf_int z, float* out4) {
  if (method == VF_GRAD_SOBEL) {
    vf_sobel_at(p, vol, x, y, z, out4);
    return;
  }
  const vf_int nx = p->dims[0], ny = p->dims[1], nz = p->dims[2];
  const vf_int up = method == VF_GRAD_BACKWARD ? 0 : 1, down = method == VF_GRAD_FORWARD ? 0 : 1;
  const float scale = method == VF_GRAD_CENTRAL ? 0.5f : 1.0f;
  const long sy = nx, sz = (long)nx * ny;
  const float gx = vol[vf_clampi(x + up, 0, nx - 1) + sy * y + sz * z] -
                   vol[vf_clampi(x - down, 0, nx - 1) + sy * y + sz * z];
  const float gy = vol[x + sy * vf_clampi(y + up, 0, ny - 1) + sz * z] -
                   vol[x + sy * vf_clampi(y - down, 0, ny - 1) + sz * z];
  const float gz = vol[x + sy * y + sz * vf_clampi(z + up, 0, nz - 1)] -
                   vol[x + sy * y + sz * vf_clampi(z - down, 0, nz - 1)];
  const VfVec3 gw =
      vf_finite_gradient(vf_xform(p->g2w, vf_vec3(gx * scale, gy * scale, gz * scale), 0.0f));
  out4[0] = gw.x;
  out4[1] = gw.y;
  out4[2] = gw.z;
  out4[3] = vf_length(gw);
}

/* --- On the fly --- */
/* The differentiated field at voxel position pos: slot k's property (VF_GFIELD_CHANNELS),
   the density, or the norm (interpolated from the corners' norms, as the precomputed norm
   volume is). On their own grids the channels are sampled there, and the norm is that of
   those samples (the material modes' density lies on one grid). */
VF_FN float vf_field_at(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props, long nvox,
                        VfVec3 pos, vf_int field, vf_int k) {
  if (VF_OWN(p)) { /* channels on their own grids: the field's own samples at pos */
    if (field == VF_GFIELD_CHANNELS) return vf_own_value(p, props, k, pos);
    float s = 0.0f;
    for (vf_int j = 0; j < p->props; ++j) {
      const float v = vf_own_value(p, props, j, pos);
      s += v * v;
    }
    return vf_sqrt(s);
  }
  const VfLerp l = vf_lerp_at(p, pos);
  if (field == VF_GFIELD_CHANNELS) return vf_lerp(props + p->active[k] * nvox, l, 1, 0);
  if (field == VF_GFIELD_DENSITY) {
    float d = 0.0f;
    for (vf_int j = 0; j < p->props; ++j)
      d += p->material[j][3] * vf_lerp(props + p->active[j] * nvox, l, 1, 0);
    return d;
  }
  float c[8];
  for (vf_int corner = 0; corner < 8; ++corner) {
    const long i =
        l.i000 + (corner & 1 ? l.dx : 0) + (corner & 2 ? l.dy : 0) + (corner & 4 ? l.dz : 0);
    c[corner] = vf_norm_at(p, props, nvox, i);
  }
  const float c00 = c[0] + l.fx * (c[1] - c[0]), c10 = c[2] + l.fx * (c[3] - c[2]);
  const float c01 = c[4] + l.fx * (c[5] - c[4]), c11 = c[6] + l.fx * (c[7] - c[6]);
  const float c0 = c00 + l.fy * (c10 - c00), c1 = c01 + l.fy * (c11 - c01);
  return c0 + l.fz * (c1 - c0);
}
VF_FN float vf_field_off(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                         long nvox, VfVec3 pos, vf_int field, vf_int k, float dx, float dy,
                         float dz) {
  return vf_field_at(p, props, nvox, vf_vec3(pos.x + dx, pos.y + dy, pos.z + dz), field, k);
}

/* The gradient of method VF_GRAD_* at voxel position pos, world units: the stencil of
   vf_gradient_at applied to trilinear samples at whole-voxel offsets. */
VF_FN VfVec3 vf_gradient_otf(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props,
                             long nvox, VfVec3 pos, vf_int method, vf_int field, vf_int k) {
  float gx = 0.0f, gy = 0.0f, gz = 0.0f;
  if (method == VF_GRAD_SOBEL) {
    for (vf_int dz = -1; dz <= 1; ++dz) {
      const float wz = dz == 0 ? 2.0f : 1.0f;
      for (vf_int dy = -1; dy <= 1; ++dy) {
        const float wy = dy == 0 ? 2.0f : 1.0f;
        for (vf_int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue; /* weight 0 in every component */
          const float wx = dx == 0 ? 2.0f : 1.0f;
          const float v =
              vf_field_off(p, props, nvox, pos, field, k, (float)dx, (float)dy, (float)dz);
          gx += (float)dx * wy * wz * v;
          gy += (float)dy * wx * wz * v;
          gz += (float)dz * wx * wy * v;
        }
      }
    }
    gx /= 32.0f;
    gy /= 32.0f;
    gz /= 32.0f;
  } else if (method == VF_GRAD_CENTRAL) {
    gx = 0.5f * (vf_field_off(p, props, nvox, pos, field, k, 1.0f, 0.0f, 0.0f) -
                 vf_field_off(p, props, nvox, pos, field, k, -1.0f, 0.0f, 0.0f));
    gy = 0.5f * (vf_field_off(p, props, nvox, pos, field, k, 0.0f, 1.0f, 0.0f) -
                 vf_field_off(p, props, nvox, pos, field, k, 0.0f, -1.0f, 0.0f));
    gz = 0.5f * (vf_field_off(p, props, nvox, pos, field, k, 0.0f, 0.0f, 1.0f) -
                 vf_field_off(p, props, nvox, pos, field, k, 0.0f, 0.0f, -1.0f));
  } else {
    const float c = vf_field_at(p, props, nvox, pos, field, k);
    const float s = method == VF_GRAD_FORWARD ? 1.0f : -1.0f;
    gx = s * (vf_field_off(p, props, nvox, pos, field, k, s, 0.0f, 0.0f) - c);
    gy = s * (vf_field_off(p, props, nvox, pos, field, k, 0.0f, s, 0.0f) - c);
    gz = s * (vf_field_off(p, props, nvox, pos, field, k, 0.0f, 0.0f, s) - c);
  }
  return vf_finite_gradient(vf_xform(p->g2w, vf_vec3(gx, gy, gz), 0.0f));
}

/* f_grad on the fly: ngrad gradients at the sample's voxel position, |g| of each. */
VF_FN void vf_otf_grads(VF_CONSTANT const RaycastParams* p, const VF_GLOBAL float* props, long nvox,
                        vf_int method, vf_int field, vf_int ngrad, VfSample* s) {
  for (vf_int k = 0; k < ngrad; ++k) {
    s->g[k] = vf_gradient_otf(p, props, nvox, s->vpos, method, field, k);
    s->gmag[k] = vf_length(s->g[k]);
  }
}
/* The norm's one gradient for every one of n slots. */
VF_FN void vf_spread_grads(VfSample* s, vf_int n) {
  for (vf_int k = 1; k < n; ++k) {
    s->g[k] = s->g[0];
    s->gmag[k] = s->gmag[0];
  }
}

#endif
