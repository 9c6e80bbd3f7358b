/* The roofline probes' arithmetic, shared by roofline.cl and its scalar reference
   (roofline.cpp): the starting value of each FMA chain and one chain's step. */
#ifndef VOXFUSE_ROOFLINE_SHARED_H
#define VOXFUSE_ROOFLINE_SHARED_H

#include "common/portable.h"

/* Each work item of roofline_fma runs VF_ROOFLINE_CHAINS independent chains of
   VF_ROOFLINE_LANES lanes: 8 x 16 = 128 values, each x <- x * a + b per iteration, so one
   item-iteration is 2 * 128 flops. */
#define VF_ROOFLINE_CHAINS 8
#define VF_ROOFLINE_LANES 16
#define VF_ROOFLINE_VALUES (VF_ROOFLINE_CHAINS * VF_ROOFLINE_LANES)

/* Starting value of chain c, lane l of work item i: in [0, 1.2). */
VF_FN float vf_roofline_start(vf_uint item, int chain, int lane) {
  return (float)(item % 997u) * 1e-3f + (float)lane * 1e-4f + (float)chain * 1e-2f;
}

#endif
