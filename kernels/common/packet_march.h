/* The packet kernel's march (kernels/raycast_packet.cl): its per-frame constants, each lane's
   state, and one step of every live lane up to the sample (vf_march_step lane-wise: brick
   skips, the segment's middle, the slots' trilinear values on one grid or on their own, the
   sample before for Eq. 6 and the iso crossings), and the gradient of a chosen slot there. */
#ifndef VOXFUSE_PACKET_MARCH_H
#define VOXFUSE_PACKET_MARCH_H

#include "packet_gather.h"

/* Per-frame constants of the march. */
typedef struct {
  int sy, sz;            /* index steps to the upper y and z corners (x: 1) */
  float mx, my, mz;      /* the last voxel index per axis */
  float cx, cy, cz;      /* the last lower-corner index per axis */
  float inv_ref, b, ib;  /* 1 / ref_mm, brick edge and its reciprocal */
  long nvox;             /* voxels per property volume */
  long gbase[VF_NPROPS]; /* float offset of each slot's gradient volume */
#if VF_GRAD_OTF          /* what the gradients on the fly read */
  __constant const RaycastParams* p;
  const __global float* props;
#endif
#if VF_OWN_GRIDS /* the same per slot, on its own grid */
  int osy[VF_NPROPS], osz[VF_NPROPS];
  float omx[VF_NPROPS], omy[VF_NPROPS], omz[VF_NPROPS];
  float ocx[VF_NPROPS], ocy[VF_NPROPS], ocz[VF_NPROPS];
#endif
} VfConsts;
/* Where each lane's march stands. */
typedef struct {
  vint i, last, live; /* next segment, end, the ray goes on */
  vfloat occ_end;     /* where the ray leaves the brick last found occupied */
#if VF_FUSION == VF_FUSION_CLASS || VF_ISO
  vfloat prev[VF_NPROPS], prev_t; /* the sample before (Eq. 6's dp/dt, iso's crossings), its t */
  vint started;                   /* a sample before exists */
#endif
} VfMarchState;
/* The segments a packet takes in one step: lanes in `take`, their segment bounds and
   middle, trilinear corner and weights, and the sampled value. */
typedef struct {
  vint take, at;
  vfloat ta, tb, tm, fx, fy, fz, v[VF_NPROPS];
  VfpPlace place; /* world position and depth (point lights, attenuation, depth cueing) */
#if VF_GRAD_OTF
  vfloat vx, vy, vz; /* voxel position of the sample (gradients on the fly) */
#endif
#if VF_OWN_GRIDS /* each slot's corner, weights and whether it lies in its own box */
  vint oat[VF_NPROPS], oin[VF_NPROPS];
  vfloat ofx[VF_NPROPS], ofy[VF_NPROPS], ofz[VF_NPROPS];
#endif
} VfTaken;

/* The gradient of slot j (per lane) at the segments taken: on one grid at the shared corner,
   on their own grids at slot j's own corner (0 outside its box). */
VF_FN void vfp_slot_gradients(const __global float* grads, const VfConsts* c, const VfTaken* t,
                              vint j, vfloat* gx, vfloat* gy, vfloat* gz, vfloat* gm, vint vis) {
#if VF_GRAD_OTF
  /* on the fly (vf_gradient_otf, the one-ray kernel's code): each lane in vis in turn, at
     its sample's voxel position; |g| its length, 0 elsewhere */
  VfLanesI V, J;
  VfLanesF X, Y, Z, M, PX, PY, PZ;
  V.v = vis, J.v = j, PX.v = t->vx, PY.v = t->vy, PZ.v = t->vz;
  for (int l = 0; l < VF_PACKET; ++l) {
    VfVec3 g = vf_vec3(0.0f, 0.0f, 0.0f);
    if (V.s[l])
      g = vf_gradient_otf(c->p, c->props, c->nvox, vf_vec3(PX.s[l], PY.s[l], PZ.s[l]),
                          VF_GRAD_METHOD, VF_GRAD_FIELD, J.s[l]);
    X.s[l] = g.x, Y.s[l] = g.y, Z.s[l] = g.z, M.s[l] = V.s[l] ? vf_length(g) : 0.0f;
  }
  *gx = X.v, *gy = Y.v, *gz = Z.v, *gm = M.v;
#elif VF_OWN_GRIDS
  vint at = t->oat[0], sy = c->osy[0], sz = c->osz[0], in = t->oin[0];
  vfloat fx = t->ofx[0], fy = t->ofy[0], fz = t->ofz[0];
  for (int k = 1; k < VF_NPROPS; ++k) {
    const vint on = j == k;
    at = select(at, t->oat[k], on), in = select(in, t->oin[k], on);
    sy = select(sy, (vint)c->osy[k], on), sz = select(sz, (vint)c->osz[k], on);
    fx = select(fx, t->ofx[k], on), fy = select(fy, t->ofy[k], on), fz = select(fz, t->ofz[k], on);
  }
  vfp_gradients(grads, c->gbase, j, at, sy, sz, fx, fy, fz, gx, gy, gz, gm, vis & in);
#else
  vfp_gradients(grads, c->gbase, j, t->at, (vint)c->sy, (vint)c->sz, t->fx, t->fy, t->fz, gx, gy,
                gz, gm, vis);
#endif
}

/* vf_lerp_at lane-wise: the position clamped to [0, m], its lower corner `at` (clamped to c,
   the last lower-corner index; y and z steps sy, sz) and the weights. */
VF_FN void vfp_corner_of(vfloat x, vfloat y, vfloat z, float mx, float my, float mz, float cx,
                         float cy, float cz, int sy, int sz, vint* at, vfloat* fx, vfloat* fy,
                         vfloat* fz) {
  const vfloat px = vfp_min(vfp_max(x, (vfloat)0.0f), (vfloat)mx),
               py = vfp_min(vfp_max(y, (vfloat)0.0f), (vfloat)my),
               pz = vfp_min(vfp_max(z, (vfloat)0.0f), (vfloat)mz);
  const vint x0 = vf_cvt_i(vfp_min(px, (vfloat)cx)), y0 = vf_cvt_i(vfp_min(py, (vfloat)cy)),
             z0 = vf_cvt_i(vfp_min(pz, (vfloat)cz));
  *fx = px - vf_cvt_f(x0);
  *fy = py - vf_cvt_f(y0);
  *fz = pz - vf_cvt_f(z0);
  *at = x0 + y0 * sy + z0 * sz;
}
/* The same on the reference grid. */
VF_FN void vfp_corner(const VfConsts* c, vfloat x, vfloat y, vfloat z, vint* at, vfloat* fx,
                      vfloat* fy, vfloat* fz) {
  vfp_corner_of(x, y, z, c->mx, c->my, c->mz, c->cx, c->cy, c->cz, c->sy, c->sz, at, fx, fy, fz);
}
/* vf_lerp of each slot's property volume at corner `at`, weights fx, fy, fz, into v. */
VF_FN void vfp_lerp_slots(__constant const RaycastParams* p, const __global float* props,
                          const VfConsts* c, vint at, vfloat fx, vfloat fy, vfloat fz, vfloat* v) {
  for (int k = 0; k < VF_NPROPS; ++k)
    v[k] = vfp_trilinear(props + p->active[k] * c->nvox, at, c->sy, c->sz, fx, fy, fz);
}

#if VF_OWN_GRIDS
/* vf_own_value of each slot at the reference grid's voxel position (x, y, z): its own
   position, box test, corner and weights into t, its value into t->v; own_dims[k][3]: 0 test
   the box, 1 the whole reference box lies in this one's, 2 the slot lies on the reference
   grid itself (t's shared corner serves it). */
VF_FN void vfp_own_slots(__constant const RaycastParams* p, const __global float* props,
                         const VfConsts* c, vfloat x, vfloat y, vfloat z, VfTaken* t) {
  for (int k = 0; k < VF_NPROPS; ++k) {
    if (p->own_dims[k][3] == 2) {
      t->oin[k] = (vint)-1;
      t->oat[k] = t->at, t->ofx[k] = t->fx, t->ofy[k] = t->fy, t->ofz[k] = t->fz;
    } else {
      __constant const float* m = p->own_r2o[k];
      const vfloat qx = m[0] * x + m[1] * y + m[2] * z + m[3];
      const vfloat qy = m[4] * x + m[5] * y + m[6] * z + m[7];
      const vfloat qz = m[8] * x + m[9] * y + m[10] * z + m[11];
      t->oin[k] = p->own_dims[k][3]
                      ? (vint)-1
                      : (qx >= -0.5f) & (qx <= c->omx[k] + 0.5f) & (qy >= -0.5f) &
                            (qy <= c->omy[k] + 0.5f) & (qz >= -0.5f) & (qz <= c->omz[k] + 0.5f);
      vfp_corner_of(qx, qy, qz, c->omx[k], c->omy[k], c->omz[k], c->ocx[k], c->ocy[k], c->ocz[k],
                    c->osy[k], c->osz[k], &t->oat[k], &t->ofx[k], &t->ofy[k], &t->ofz[k]);
    }
    const vfloat v = vfp_trilinear(props + p->own_at[k], t->oat[k], c->osy[k], c->osz[k], t->ofx[k],
                                   t->ofy[k], t->ofz[k]);
    t->v[k] = p->own_dims[k][3] ? v : select((vfloat)0.0f, v, t->oin[k]);
  }
}
#endif

/* The march's per-frame constants: steps, clamps, brick edge, each slot's gradient volume
   and, on their own grids, each slot's steps and clamps. */
VF_FN VfConsts vfp_consts(__constant const RaycastParams* p, const __global float* props) {
  VfConsts c;
  c.sy = p->dims[0];
  c.sz = p->dims[0] * p->dims[1];
  c.mx = (float)(p->dims[0] - 1), c.my = (float)(p->dims[1] - 1), c.mz = (float)(p->dims[2] - 1);
  c.cx = vf_max(c.mx - 1.0f, 0.0f), c.cy = vf_max(c.my - 1.0f, 0.0f);
  c.cz = vf_max(c.mz - 1.0f, 0.0f);
  c.inv_ref = 1.0f / p->ref_mm;
  c.b = (float)p->brick, c.ib = 1.0f / c.b;
  c.nvox = (long)p->dims[0] * p->dims[1] * p->dims[2];
#if VF_GRAD_OTF
  c.p = p, c.props = props;
#endif
  for (int k = 0; k < VF_NPROPS; ++k) {
#if VF_OWN_GRIDS
    __constant const int* n = p->own_dims[k];
    c.gbase[k] = (long)p->own_gat[k] * 4;
    c.osy[k] = n[0], c.osz[k] = n[0] * n[1];
    c.omx[k] = (float)(n[0] - 1), c.omy[k] = (float)(n[1] - 1), c.omz[k] = (float)(n[2] - 1);
    c.ocx[k] = vf_max(c.omx[k] - 1.0f, 0.0f), c.ocy[k] = vf_max(c.omy[k] - 1.0f, 0.0f);
    c.ocz[k] = vf_max(c.omz[k] - 1.0f, 0.0f);
#elif VF_GRAD_NORM /* the norm's one gradient volume serves every slot */
    c.gbase[k] = 0;
#else
    c.gbase[k] = k * c.nvox * 4;
#endif
  }
  return c;
}
/* Each lane's march from its first segment to its last (vfp_setup's). */
VF_FN VfMarchState vfp_march_start(const VfPacket* q, vint first, vint last) {
  VfMarchState st;
  st.i = first;
  st.last = last;
  st.live = st.i < st.last;
  st.occ_end = -HUGE_VALF;
#if VF_FUSION == VF_FUSION_CLASS || VF_ISO
  for (int k = 0; k < VF_NPROPS; ++k) st.prev[k] = 0.0f;
  st.prev_t = q->t0;
  st.started = 0;
#endif
  return st;
}

/* One step of every live lane (vf_march_step up to the sample): a lane entering an empty
   brick jumps to the first segment past it and takes nothing; the others take segment i,
   sampled at its middle, and move on to i + 1. */
VF_FN VfTaken vfp_take(__constant const RaycastParams* p, const __global float* props,
                       const __global uchar* occ, const VfConsts* c, const VfPacket* q,
                       VfMarchState* st) {
  VfTaken t;
  t.ta = q->t0 + vf_cvt_f(st->i) * q->dt;
  t.tb = vfp_min(t.ta + q->dt, q->t1);
  t.tm = 0.5f * (t.ta + t.tb);
  vfloat x, y, z;
  {
    /* vf_add(ov, vf_scale(dv, tm)): a product, then a sum, not fused */
#pragma OPENCL FP_CONTRACT OFF
    x = q->ox + q->dx * t.tm, y = q->oy + q->dy * t.tm, z = q->oz + q->dz * t.tm;
#if VF_GRAD_OTF
    t.vx = x, t.vy = y, t.vz = z;
#endif
#if VF_NEED_POS /* vf_add(o, vf_scale(d, tm)), tm * depth_per_mm */
    t.place.x = q->wox + q->wdx * t.tm, t.place.y = q->woy + q->wdy * t.tm;
    t.place.z = q->woz + q->wdz * t.tm, t.place.depth = t.tm * q->depth_per_mm;
#else
    t.place.x = t.place.y = t.place.z = t.place.depth = 0.0f;
#endif
  }
  t.take = st->live;
  if (p->brick > 0) {
    /* A brick is looked up once per entry (vf_march_step). */
    const vint look = st->live & ~(t.tm < st->occ_end);
    if (vfp_any(look)) {
      const vfloat exit = vfp_min(vfp_min(vfp_slab_exit(c->b, c->ib, x, q->ox, q->ix),
                                          vfp_slab_exit(c->b, c->ib, y, q->oy, q->iy)),
                                  vfp_slab_exit(c->b, c->ib, z, q->oz, q->iz));
      const vint o = vfp_gather_occ(occ, vfp_brick_index(p, x, y, z));
      st->occ_end = select(st->occ_end, exit, look & (o != 0));
      const vint empty = look & (o == 0);
      const vint next = -vf_cvt_i(vfp_floor((q->t0 - exit) * q->inv_dt + 0.5f));
      st->i = select(st->i, max(st->i, next - 1) + 1, empty);
      st->live = select(st->live, st->i < st->last, empty);
      t.take = st->live & ~empty;
#if VF_FUSION == VF_FUSION_CLASS
      /* skipped samples are transparent and have p = 0 (vf_march_step) */
      for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], (vfloat)0.0f, empty);
      st->prev_t = select(st->prev_t, q->t0 + (vf_cvt_f(st->i) - 0.5f) * q->dt, empty);
      st->started |= empty;
#elif VF_ISO
      st->started &= ~empty; /* vf_march_iso reads the sample before the next one again */
#endif
    }
  }
  vfp_corner(c, x, y, z, &t.at, &t.fx, &t.fy, &t.fz);
#if VF_OWN_GRIDS
  vfp_own_slots(p, props, c, x, y, z, &t);
#else
  vfp_lerp_slots(p, props, c, t.at, t.fx, t.fy, t.fz, t.v);
#endif
#if VF_ISO
  /* vf_march_iso: a ray's first segment is its own predecessor (no crossing); a lane
     starting elsewhere (its first occupied segment, or past a skip) samples the middle of
     the segment before */
  const vint fresh = t.take & ~st->started;
  if (vfp_any(fresh)) {
    const vint first = fresh & (st->i == 0), again = fresh & (st->i != 0);
    for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], t.v[k], first);
    st->prev_t = select(st->prev_t, t.tm, first);
    if (vfp_any(again)) {
      const vfloat pt = q->t0 + (vf_cvt_f(st->i) - 0.5f) * q->dt;
      vfloat bx, by, bz, bfx, bfy, bfz, bv[VF_NPROPS];
      {
#pragma OPENCL FP_CONTRACT OFF
        bx = q->ox + q->dx * pt, by = q->oy + q->dy * pt, bz = q->oz + q->dz * pt;
      }
      vint bat;
      vfp_corner(c, bx, by, bz, &bat, &bfx, &bfy, &bfz);
      vfp_lerp_slots(p, props, c, bat, bfx, bfy, bfz, bv);
      for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], bv[k], again);
      st->prev_t = select(st->prev_t, pt, again);
    }
    st->started |= t.take;
  }
#endif
#if VF_FUSION == VF_FUSION_CLASS
  /* a ray's first sample has no predecessor: f'(k) = 0 */
  const vint first = t.take & ~st->started;
  for (int k = 0; k < VF_NPROPS; ++k) st->prev[k] = select(st->prev[k], t.v[k], first);
  st->prev_t = select(st->prev_t, t.tm - q->dt, first);
  st->started |= t.take;
#endif
  st->i = select(st->i, st->i + 1, t.take);
  st->live = select(st->live, st->i < st->last, t.take);
  return t;
}

#endif
