// The packet kernel's side of the device ray caster (kernels/raycast_packet.cl): which frames
// it serves, its planar copy of the transfer-function table and its half gradients.
#include <algorithm>
#include <cmath>

#include "render/raycast_setup.hpp"
#include "voxfuse/device.hpp"
#include "voxfuse/errors.hpp"

namespace voxfuse::render_detail {

int packet_rays(const Setup& s, const RenderSettings& st, const DeviceInfo& d, bool images,
                size_t nvox) {
  const RaycastParams& p = s.params;
  const bool fits = s.slots == 1 && s.source.empty() && !images && !s.otf &&
                    nvox < (size_t(1) << 31) && p.dims[0] > 1 && p.dims[1] > 1 && p.dims[2] > 1 &&
                    (p.fusion == VF_FUSION_PF_OPP || p.fusion == VF_FUSION_MF_OPP ||
                     p.fusion == VF_FUSION_CF_OPP) &&
                    (p.decision == VF_DECISION_MAX || p.decision == VF_DECISION_PROPORTIONAL) &&
                    (p.shade_model == VF_SHADE_EA || p.shade_model == VF_SHADE_PHONG) &&
                    !p.point_lights && !p.attenuate && !p.depth_cueing && !p.surfaces;
  if (!fits || st.packet == 0) return 0;
  if (st.packet < 0) return d.type == "cpu" ? 16 : 0;
  return st.packet == 8 ? 8 : 16;
}

std::vector<float> packet_table(const Setup& s) {
  std::vector<float> planar(4 * VF_TF_SIZE);
  for (int e = 0; e < VF_TF_SIZE; ++e)
    for (int c = 0; c < 4; ++c) planar[c * VF_TF_SIZE + e] = s.tf[e * 4 + c];
  return planar;
}

HalfGradients half_gradients(Device& device, const cl::Buffer& grads, size_t nvox) {
  // A power of two that brings the largest component to at most 2^15 (half's range ends at
  // 65504; without it values of 1e8 shade wrong): the directions Phong reads are unchanged.
  std::vector<float> g(nvox * 4);
  cl_guard("reading the gradient volume back",
           [&] { device.queue().enqueueReadBuffer(grads, CL_TRUE, 0, g.size() * 4, g.data()); });
  float big = 0;
  for (size_t i = 0; i < g.size(); ++i)
    if (i % 4 != 3) big = std::max(big, std::abs(g[i]));
  int e = 0;
  if (big > 0) std::frexp(big, &e);  // big < 2^e
  HalfGradients h;
  h.scale = std::ldexp(1.0f, std::clamp(15 - e, -100, 100));
  h.buffer = device.buffer(CL_MEM_READ_WRITE, nvox * 8, "render half gradient volume");
  cl_guard("converting gradients to half (kernels/raycast_prep.cl)", [&] {
    cl::Kernel k = device.kernel("raycast_prep.cl", "raycast_half");
    k.setArg(0, grads);
    k.setArg(1, h.buffer);
    k.setArg(2, cl_long(nvox));
    k.setArg(3, h.scale);
    device.launch(k, cl::NDRange(nvox), cl::NullRange, "kernel raycast_half");
    device.queue().finish();
  });
  return h;
}

}  // namespace voxfuse::render_detail
