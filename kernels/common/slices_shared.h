/* Parameters of the slice-colouring kernel, shared by host and device (fixed-width fields). */
#ifndef VOXFUSE_SLICES_SHARED_H
#define VOXFUSE_SLICES_SHARED_H

#include "portable.h"

#define VF_SLICES_MAX_PROPS 16

typedef struct {
  vf_int dims[4]; /* nx, ny, nz, unused */
  vf_int props;   /* K planar property volumes */
  vf_int axis;    /* normal of the slice: 0 sagittal (x), 1 coronal (y), 2 axial (z) */
  vf_int width, height;
  float slice;  /* voxel coordinate along axis */
  float step_u; /* voxels per pixel along the image's horizontal axis */
  float step_v; /* voxels per pixel along the vertical axis (rows run top to bottom) */
  float pad;
  float colour[VF_SLICES_MAX_PROPS][4]; /* C_k (rgb, a unused) */
  float window[VF_SLICES_MAX_PROPS][2]; /* property value mapped to weight 0 and to weight 1 */
} SliceParams;

/* Voxel coordinates (x, y, z) of pixel (px, py): u runs along the first in-plane axis,
   rows run from the top (largest second in-plane coordinate) down. */
VF_FN void vf_slice_voxel(const SliceParams* p, vf_int px, vf_int py, float* xyz) {
  const vf_int a = p->axis;
  const vf_int ua = a == 0 ? 1 : 0;
  const vf_int va = a == 2 ? 1 : 2;
  const float u = ((float)px + 0.5f) * p->step_u - 0.5f;
  const float v = (float)p->dims[va] - ((float)py + 0.5f) * p->step_v - 0.5f;
  xyz[a] = p->slice;
  xyz[ua] = u;
  xyz[va] = v;
}

/* Eq. 2 of the first paper, windowed: C = sum_k C_k * clamp((v_k - lo_k) / (hi_k - lo_k)). */
VF_FN float vf_slice_weight(const SliceParams* p, vf_int k, float value) {
  const float lo = p->window[k][0], hi = p->window[k][1];
  return vf_clamp01((value - lo) / (hi - lo));
}

#endif
