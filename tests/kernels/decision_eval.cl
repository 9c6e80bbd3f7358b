/* Evaluates the decision expression the host prepends (VF_EXPR_OPP or VF_EXPR_MPP, from
   host/render/decision/decision_expr.cpp) on a batch of inputs, exactly as kernels/raycast.cl's
   decision hooks do, so tests can hold the emitted code against the reference's
   interpretation of the same tree. -D VF_N=n inputs.
   in: per item 7n floats (p_1..p_n, g_1..g_n, a_1..a_n, then rgba of each input);
   out: per item 2n floats, the raw
   value(s) then the decision (OPP: the 0-based index; MPP: the normalised weights). */
#include "common/decision.h"

__kernel void decision_eval(__global const float* in, __global float* out, int count) {
#pragma OPENCL FP_CONTRACT OFF
  const int i = get_global_id(0);
  if (i >= count) return;
  float P[VF_RC_MAX_PROPS], G[VF_RC_MAX_PROPS], A[VF_RC_MAX_PROPS], W[VF_RC_MAX_PROPS];
  float C[4 * VF_RC_MAX_PROPS];
  __global const float* item = in + (long)i * 7 * VF_N;
  for (int k = 0; k < VF_N; ++k) {
    P[k] = item[k];
    G[k] = item[VF_N + k];
    A[k] = item[2 * VF_N + k];
    for (int c = 0; c < 4; ++c) C[4 * k + c] = item[3 * VF_N + 4 * k + c];
    W[k] = 0.0f;
  }
  __global float* o = out + (long)i * 2 * VF_N;
#ifdef VF_EXPR_OPP
  const float v = VF_EXPR_OPP(P, G, A, C);
  o[0] = v;
  o[VF_N] = (float)vf_x_index(v, VF_N);
#else
  VF_EXPR_MPP(P, G, A, C, W);
  for (int k = 0; k < VF_N; ++k) o[k] = W[k];
  vf_x_weights(P, VF_N, W);
  for (int k = 0; k < VF_N; ++k) o[VF_N + k] = W[k];
#endif
}
