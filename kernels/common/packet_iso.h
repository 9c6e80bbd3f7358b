/* The packet kernel's iso-surface crossings (kernels/raycast_packet.cl, VF_FUSION_ISO): the
   packets find them, common/iso.h refines, shades and composites each lane's. */
#ifndef VOXFUSE_PACKET_ISO_H
#define VOXFUSE_PACKET_ISO_H

#if VF_ISO
#include "iso.h"
/* Lane l of v. */
VF_FN float vfp_lane(vfloat v, int l) {
  VfLanesF u;
  u.v = v;
  return u.s[l];
}
/* vf_march_iso's segment for the lanes in `cross` (some slot's p_k crosses p->iso between
   the sample before and this one): each lane's surfaces refined, shaded and composited into
   its colour (ar..aa) and depth z by common/iso.h, one lane at a time (crossings are few;
   the march that finds them runs on the packet). */
VF_FN void vfp_iso_lanes(__constant const RaycastParams* p, const __global float* props,
                         const VfConsts* c, const VfPacket* q, const VfMarchState* st,
                         const VfTaken* t, vint cross, vfloat* ar, vfloat* ag, vfloat* ab,
                         vfloat* aa, vfloat* z) {
  VfLanesI X;
  VfLanesF R, G, B, A, Z;
  X.v = cross, R.v = *ar, G.v = *ag, B.v = *ab, A.v = *aa, Z.v = *z;
  for (int l = 0; l < VF_PACKET; ++l) {
    if (!X.s[l]) continue;
    float fa[VF_NPROPS], fb[VF_NPROPS];
    for (int k = 0; k < VF_NPROPS; ++k)
      fa[k] = vfp_lane(st->prev[k], l), fb[k] = vfp_lane(t->v[k], l);
    const VfVec3 ov = vf_vec3(vfp_lane(q->ox, l), vfp_lane(q->oy, l), vfp_lane(q->oz, l));
    const VfVec3 dv = vf_vec3(vfp_lane(q->dx, l), vfp_lane(q->dy, l), vfp_lane(q->dz, l));
    const VfVec3 d = vf_vec3(vfp_lane(q->wdx, l), vfp_lane(q->wdy, l), vfp_lane(q->wdz, l));
    const VfIsoLights lights = {
        vf_vec3(vfp_lane(q->wox, l), vfp_lane(q->woy, l), vfp_lane(q->woz, l)), d,
        vfp_lane(q->depth_per_mm, l),
        (VF_POINT_LIGHTS ? VF_ISO_POINT : 0) | (VF_ATTEN ? VF_ISO_ATTEN : 0) |
            (VF_DEPTH_CUE ? VF_ISO_CUE : 0)};
    VfRgba acc = vf_rgba(R.s[l], G.s[l], B.s[l], A.s[l]);
    vf_iso_segment(p, props, c->nvox, VF_NPROPS, ov, dv, vf_scale(d, -1.0f),
                   vfp_lane(st->prev_t, l), fa, vfp_lane(t->tm, l), fb, VF_SURFACES, lights, &acc,
                   &Z.s[l]);
    R.s[l] = acc.r, G.s[l] = acc.g, B.s[l] = acc.b, A.s[l] = acc.a;
  }
  *ar = R.v, *ag = G.v, *ab = B.v, *aa = A.v, *z = Z.v;
}
#endif

#endif
