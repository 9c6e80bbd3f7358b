/* The packet kernel's rays (kernels/raycast_packet.cl): the tile's camera rays clipped to the
   volume and to the occupied region, empty-space skipping's brick lookups lane-wise, and the
   pixels the packet writes. After the lane code (common/phong_ops.h's VfpView). */
#ifndef VOXFUSE_PACKET_RAY_H
#define VOXFUSE_PACKET_RAY_H

/* Empty-space skipping (occupancy.h) lane-wise: the brick holding each lane's position. */
VF_FN vint vfp_brick_index(__constant const RaycastParams* p, vfloat x, vfloat y, vfloat z) {
  const float ib = 1.0f / (float)p->brick;
  const vint bx = clamp(vf_cvt_i(vfp_floor(x * ib)), 0, p->bdims[0] - 1);
  const vint by = clamp(vf_cvt_i(vfp_floor(y * ib)), 0, p->bdims[1] - 1);
  const vint bz = clamp(vf_cvt_i(vfp_floor(z * ib)), 0, p->bdims[2] - 1);
  return bx + p->bdims[0] * (by + p->bdims[1] * bz);
}
/* One axis of vf_brick_exit: t where the ray leaves the brick slab along it (no limit on an
   axis the ray runs parallel to, inv = 0). */
VF_FN vfloat vfp_slab_exit(float b, float ib, vfloat pos, vfloat o, vfloat inv) {
  const vfloat lo = vfp_floor(pos * ib) * b;
  const vfloat edge = select(lo, lo + b, inv > 0.0f);
  return select((edge - o) * inv, (vfloat)3.0e38f, inv == 0.0f);
}

/* The rays of one packet: constants per lane. */
typedef struct {
  vfloat ox, oy, oz, dx, dy, dz;       /* voxel-space origin and direction */
  vfloat wox, woy, woz, wdx, wdy, wdz; /* world origin and unit direction */
  vfloat ix, iy, iz;                   /* 1 / direction, 0 on parallel axes */
  vfloat t0, t1, dt, inv_dt;           /* segments */
  vfloat vox_per_mm, depth_per_mm;     /* voxels and depth (mm) per mm along the ray */
  VfpView view; /* toward the viewer, and the directional lights' half vectors */
} VfPacket;

/* The packet's rays, lane k at pixel (tx + k % VF_TILE_W, ty + k / VF_TILE_W): vf_ray_setup
   lane-wise (camera ray, clipped to the volume box, segments, the first and last that may be
   occupied), the same operations in the same order, without contraction where the scalar
   code's products and sums sit in separate helpers. [first, last) is empty for a lane outside
   the image or whose ray misses the volume or every occupied brick. */
VF_FN void vfp_setup(__constant const RaycastParams* p, int tx, int ty, VfPacket* q, vint* first,
                     vint* last) {
#pragma OPENCL FP_CONTRACT OFF
#if VF_PACKET == 16
  const vint lx = (vint)(0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3);
  const vint ly = (vint)(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3);
#else
  const vint lx = (vint)(0, 1, 2, 3, 0, 1, 2, 3), ly = (vint)(0, 0, 0, 0, 1, 1, 1, 1);
#endif
  const vint px = tx + lx, py = ty + ly;
  /* vf_camera_ray */
  const vfloat u = 2.0f * (vf_cvt_f(px) + 0.5f) / (float)p->width - 1.0f;
  const vfloat v = 1.0f - 2.0f * (vf_cvt_f(py) + 0.5f) / (float)p->height;
  const vfloat ofx = p->right[0] * u + p->up[0] * v, ofy = p->right[1] * u + p->up[1] * v,
               ofz = p->right[2] * u + p->up[2] * v;
  const float ortho = (float)p->ortho, persp = 1.0f - ortho;
  const vfloat wox = p->eye[0] + ofx * ortho, woy = p->eye[1] + ofy * ortho,
               woz = p->eye[2] + ofz * ortho;
  q->wox = wox, q->woy = woy, q->woz = woz;
  vfloat wdx = p->forward[0] + ofx * persp, wdy = p->forward[1] + ofy * persp,
         wdz = p->forward[2] + ofz * persp;
  {
#pragma OPENCL FP_CONTRACT ON
    const vfloat len = native_sqrt(wdx * wdx + wdy * wdy + wdz * wdz); /* vf_length */
    const vfloat inv = 1.0f / len;
    wdx *= inv;
    wdy *= inv;
    wdz *= inv;
    /* vf_xform with w2v: a point (w = 1) and a direction (w = 0) */
    __constant const float* m = p->w2v;
    q->ox = m[0] * wox + m[1] * woy + m[2] * woz + m[3];
    q->oy = m[4] * wox + m[5] * woy + m[6] * woz + m[7];
    q->oz = m[8] * wox + m[9] * woy + m[10] * woz + m[11];
    q->dx = m[0] * wdx + m[1] * wdy + m[2] * wdz;
    q->dy = m[4] * wdx + m[5] * wdy + m[6] * wdz;
    q->dz = m[8] * wdx + m[9] * wdy + m[10] * wdz;
  }
  q->wdx = wdx, q->wdy = wdy, q->wdz = wdz;
  q->depth_per_mm = wdx * p->forward[0] + wdy * p->forward[1] + wdz * p->forward[2]; /* vf_dot */
  q->view.vx = -wdx, q->view.vy = -wdy, q->view.vz = -wdz;
  vfp_half_vectors(p, &q->view);
  /* vf_clip_box */
  const float lo[3] = {-0.5f, -0.5f, -0.5f};
  const float hi[3] = {(float)p->dims[0] - 0.5f, (float)p->dims[1] - 0.5f,
                       (float)p->dims[2] - 0.5f};
  vint alive = (px < p->width) & (py < p->height) &
               vfp_clip_range(lo, hi, q->ox, q->oy, q->oz, q->dx, q->dy, q->dz, &q->t0, &q->t1);
  {
#pragma OPENCL FP_CONTRACT ON
    q->vox_per_mm = native_sqrt(q->dx * q->dx + q->dy * q->dy + q->dz * q->dz);
  }
  q->dt = p->step_vox / q->vox_per_mm;
  q->inv_dt = 1.0f / q->dt;
  q->ix = vfp_inverse(q->dx), q->iy = vfp_inverse(q->dy), q->iz = vfp_inverse(q->dz);
  const vint steps = vf_cvt_i(ceil((q->t1 - q->t0) / q->dt));
  vint i = 0, end = steps;
  if (p->brick > 0) { /* vf_occupied_segments */
    const float olo[3] = {p->occ_lo[0], p->occ_lo[1], p->occ_lo[2]};
    const float ohi[3] = {p->occ_hi[0], p->occ_hi[1], p->occ_hi[2]};
    vfloat a, b;
    alive &= vfp_clip_range(olo, ohi, q->ox, q->oy, q->oz, q->dx, q->dy, q->dz, &a, &b);
    i = vf_cvt_i(vfp_max(vfp_floor((a - q->t0) / q->dt - 0.5f), (vfloat)0.0f));
    end = vf_cvt_i(vfp_min(vfp_floor((b - q->t0) / q->dt + 0.5f) + 2.0f, vf_cvt_f(steps)));
  }
  /* A lane without a ray samples nothing and keeps finite values. */
  const vfloat zero = 0.0f;
  q->ox = select(zero, q->ox, alive), q->oy = select(zero, q->oy, alive);
  q->oz = select(zero, q->oz, alive), q->dx = select(zero, q->dx, alive);
  q->dy = select(zero, q->dy, alive), q->dz = select(zero, q->dz, alive);
  q->ix = select(zero, q->ix, alive), q->iy = select(zero, q->iy, alive);
  q->iz = select(zero, q->iz, alive), q->t0 = select(zero, q->t0, alive);
  q->t1 = select(zero, q->t1, alive), q->dt = select(zero, q->dt, alive);
  q->inv_dt = select(zero, q->inv_dt, alive);
  *first = select((vint)0, i, alive);
  *last = select((vint)0, end, alive);
}

/* Each lane's pixel: vf_finish of its colour (ar, ag, ab, aa), its depth z and its sample
   count n. */
VF_FN void vfp_store(__constant const RaycastParams* p, int tx, int ty, vfloat ar, vfloat ag,
                     vfloat ab, vfloat aa, vfloat z, vint n, __global float4* out,
                     __global float* depth, __global int* samples) {
  VfLanesF R, G, B, A, Zd;
  VfLanesI N;
  R.v = ar, G.v = ag, B.v = ab, A.v = aa, Zd.v = z, N.v = n;
  for (int k = 0; k < VF_PACKET; ++k) {
    const int px = tx + k % VF_TILE_W, py = ty + k / VF_TILE_W;
    if (px >= p->width || py >= p->height) continue;
    const VfRgba fin = vf_finish(p, vf_rgba(R.s[k], G.s[k], B.s[k], A.s[k]));
    const int at = py * p->width + px;
    out[at] = (float4)(fin.r, fin.g, fin.b, fin.a);
    depth[at] = Zd.s[k];
    samples[at] = N.s[k];
  }
}

#endif
