/* Resampling a volume at the voxels of a reference grid: the reference voxel (i, j, k) maps
   through ref-voxel -> world -> source-voxel (one 3x4 matrix) to a point sampled trilinearly
   or with a Lanczos-3 windowed sinc; points outside the source's voxel box are invalid (value
   0). Shared by kernels/resample.cl and the scalar reference in host/study/resample.cpp. */
#ifndef VOXFUSE_RESAMPLE_SHARED_H
#define VOXFUSE_RESAMPLE_SHARED_H

#include "portable.h"
#include "trilinear.h"

#ifdef __OPENCL_VERSION__
#define vf_sin native_sin
#define vf_cos native_cos
#else
#define vf_sin std::sin
#define vf_cos std::cos
#endif

#define VF_RESAMPLE_TRILINEAR 0
#define VF_RESAMPLE_SINC 1
#define VF_RESAMPLE_SINC_RADIUS 3

typedef struct {
  float m[12];        /* ref voxel -> source voxel, row-major 3x4 */
  vf_int src_dims[4]; /* x, y, z, unused */
  vf_int ref_dims[4];
  vf_int method; /* VF_RESAMPLE_* */
  vf_int pad[3];
} ResampleParams;

/* The source-voxel point of reference voxel (i, j, k). */
VF_FN void vf_resample_point(const ResampleParams* p, vf_int i, vf_int j, vf_int k, float* q) {
  for (int r = 0; r < 3; ++r)
    q[r] = p->m[r * 4] * (float)i + p->m[r * 4 + 1] * (float)j + p->m[r * 4 + 2] * (float)k +
           p->m[r * 4 + 3];
}

/* Inside the source's voxel box: within half a voxel of the outer voxel centres. */
VF_FN int vf_resample_inside(const ResampleParams* p, const float* q) {
  for (int a = 0; a < 3; ++a)
    if (!(q[a] >= -0.5f && q[a] <= (float)p->src_dims[a] - 0.5f)) return 0;
  return 1;
}

/* Lanczos-3 weights of the 6 taps c = floor(q) - 2 + t at offsets x_t = fr + 2 - t
   (fr = q - floor(q)): sinc(x) sinc(x / 3) = 3 sin(pi x) sin(pi x / 3) / (pi x)^2, with
   sin(pi x_t) = (-1)^t sin(pi fr) and sin(pi x_t / 3) from sin and cos of pi fr / 3 and
   the constant angles pi (2 - t) / 3: three sines per axis instead of twelve. */
VF_FN void vf_lanczos3_taps(float fr, float* w) {
  const float pi = 3.14159265f;
  const float s1 = vf_sin(pi * fr), s3 = vf_sin(pi * fr / 3.0f), c3 = vf_cos(pi * fr / 3.0f);
  /* sin and cos of pi (2 - t) / 3 for t = 0..5 */
  const float ks[6] = {0.8660254f, 0.8660254f, 0.0f, -0.8660254f, -0.8660254f, 0.0f};
  const float kc[6] = {-0.5f, 0.5f, 1.0f, 0.5f, -0.5f, -1.0f};
  float sum = 0.0f;
  for (int t = 0; t < 6; ++t) {
    const float x = fr + 2.0f - (float)t;
    const float sx = (t & 1) ? -s1 : s1, sx3 = s3 * kc[t] + c3 * ks[t];
    const float px = pi * x;
    w[t] = vf_fabs(x) < 1e-4f ? 1.0f : 3.0f * sx * sx3 / (px * px);
    sum += w[t];
  }
  for (int t = 0; t < 6; ++t) w[t] /= sum;
}

/* Windowed-sinc sample at q, taps clamped to the edge voxels, weights normalised per axis. */
VF_FN float vf_sinc_sample(const VF_GLOBAL float* vol, vf_int nx, vf_int ny, vf_int nz,
                           const float* q) {
  const vf_int n[3] = {nx, ny, nz};
  float w[3][6];
  vf_int idx[3][6];
  for (int a = 0; a < 3; ++a) {
    const float base = vf_floor(q[a]);
    vf_lanczos3_taps(q[a] - base, w[a]);
    for (int t = 0; t < 6; ++t) idx[a][t] = vf_clampi((vf_int)base - 2 + t, 0, n[a] - 1);
  }
  const long sy = (long)nx, sz = (long)nx * (long)ny;
  float acc = 0.0f;
  for (int tz = 0; tz < 6; ++tz) {
    float accy = 0.0f;
    for (int ty = 0; ty < 6; ++ty) {
      const VF_GLOBAL float* row = vol + idx[1][ty] * sy + idx[2][tz] * sz;
      float accx = 0.0f;
      for (int tx = 0; tx < 6; ++tx) accx += w[0][tx] * row[idx[0][tx]];
      accy += w[1][ty] * accx;
    }
    acc += w[2][tz] * accy;
  }
  return acc;
}

/* One reference voxel: its value (0 outside) and whether it was inside the source. */
VF_FN float vf_resample_voxel(const ResampleParams* p, const VF_GLOBAL float* vol, vf_int i,
                              vf_int j, vf_int k, int* valid) {
  float q[3];
  vf_resample_point(p, i, j, k, q);
  *valid = vf_resample_inside(p, q);
  if (!*valid) return 0.0f;
  if (p->method == VF_RESAMPLE_SINC)
    return vf_sinc_sample(vol, p->src_dims[0], p->src_dims[1], p->src_dims[2], q);
  return vf_trilinear(vol, p->src_dims[0], p->src_dims[1], p->src_dims[2], q[0], q[1], q[2]);
}

#endif
