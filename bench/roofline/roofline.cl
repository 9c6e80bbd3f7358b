// Roofline probes: this device's memory bandwidth (a STREAM triad) and arithmetic peak (an
// FMA loop with independent chains), for the benchmark suite's roofline chart.
#include "roofline_shared.h"

// The float16 calls below draw clang's -Wpsabi warning on CPUs without AVX-512 (such vectors
// pass in memory there); the whole program is compiled for one target, so no call crosses
// conventions. Silenced for that reason only, as in kernels/raycast_packet.cl.
#ifdef __has_warning
#if __has_warning("-Wpsabi")
#pragma clang diagnostic ignored "-Wpsabi"
#endif
#endif

// a[i] = b[i] + s * c[i], 16 floats per work item (12 bytes moved per float: 2 reads and a
// write, the STREAM convention).
__kernel void roofline_triad(__global const float16* b, __global const float16* c,
                             __global float16* a, float s) {
  const size_t i = get_global_id(0);
  a[i] = b[i] + s * c[i];
}

// VF_ROOFLINE_CHAINS float16 chains per item, each x <- fma(x, mul, add) `iterations` times;
// out[i] = the sum of the item's 128 values (so the compiler keeps every chain).
__kernel void roofline_fma(__global float* out, int iterations, float mul, float add) {
  const uint i = (uint)get_global_id(0);
  const float16 lane = (float16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const float base = (float)(i % 997u) * 1e-3f;
  float16 x0 = base + lane * 1e-4f + 0 * 1e-2f;
  float16 x1 = base + lane * 1e-4f + 1 * 1e-2f;
  float16 x2 = base + lane * 1e-4f + 2 * 1e-2f;
  float16 x3 = base + lane * 1e-4f + 3 * 1e-2f;
  float16 x4 = base + lane * 1e-4f + 4 * 1e-2f;
  float16 x5 = base + lane * 1e-4f + 5 * 1e-2f;
  float16 x6 = base + lane * 1e-4f + 6 * 1e-2f;
  float16 x7 = base + lane * 1e-4f + 7 * 1e-2f;
  const float16 m = (float16)(mul), a = (float16)(add);
  for (int it = 0; it < iterations; ++it) {
    x0 = fma(x0, m, a);
    x1 = fma(x1, m, a);
    x2 = fma(x2, m, a);
    x3 = fma(x3, m, a);
    x4 = fma(x4, m, a);
    x5 = fma(x5, m, a);
    x6 = fma(x6, m, a);
    x7 = fma(x7, m, a);
  }
  const float16 s = ((x0 + x1) + (x2 + x3)) + ((x4 + x5) + (x6 + x7));
  out[i] = ((s.s0 + s.s1) + (s.s2 + s.s3)) + ((s.s4 + s.s5) + (s.s6 + s.s7)) +
           (((s.s8 + s.s9) + (s.sa + s.sb)) + ((s.sc + s.sd) + (s.se + s.sf)));
}
