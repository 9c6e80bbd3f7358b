// The packet kernel's side of the device ray caster (kernels/raycast_packet.cl): which frames
// it serves and its planar copy of the transfer-function table.
#include <algorithm>
#include <string>
#include <vector>

#include "render/raycast/raycast_setup.hpp"
#include "voxfuse/device.hpp"

namespace voxfuse::render_detail {

int packet_rays(const Setup& s, const RenderSettings& st, const DeviceInfo& d, bool images,
                size_t nvox) {
  const RaycastParams& p = s.params;
  // Channels through their tables under the max OPP decision (proportional is max for OPP),
  // a fixed slot or a user's decision: PF-OPP, MF-OPP and CF-OPP, each channel with its own
  // gradient (with one channel, any gradient); the multiple-property mixes; or a first-paper
  // mode over the visible materials.
  const bool opp = p.decision == VF_DECISION_MAX || p.decision == VF_DECISION_PROPORTIONAL;
  // A range table or an expression (the host's emitted source before the packet kernel's),
  // unless the study has inactive slots. One that reads colours (red1, ...) reads the
  // materials' (MF, SF: the tables' colours, which the packets gather for it) or CF's shaded
  // ones (its pipelines shaded before the decision).
  const bool ranges = p.decision == VF_DECISION_RANGES, expr = p.decision == VF_DECISION_EXPR;
  const int inputs = ranges ? st.ranges.inputs : expr ? st.expression.inputs : s.slots;
  const bool colours_on_packets = p.fusion == VF_FUSION_MF_OPP || p.fusion == VF_FUSION_MF_MPP ||
                                  p.fusion == VF_FUSION_SF_MPP || p.fusion == VF_FUSION_CF_MPP ||
                                  p.fusion == VF_FUSION_CF_OPP;
  const bool user = (ranges || expr) && (!s.colours || colours_on_packets) && s.slots == inputs;
  // OPP: one slot; MPP: fixed weights; or the user's.
  const bool fixed = p.decision == VF_DECISION_FIXED || user;
  // A gradient per channel, or the norm's one for every slot (on one grid: on their own the
  // norm's gradient is taken on the fly).
  const bool per_slot =
      s.grads == 0 || p.grad_field == VF_GFIELD_CHANNELS || p.grad_field == VF_GFIELD_NORM;
  // CF-OPP is MF-OPP with the cluster's surface (shading keeps opacity, so the shaded
  // opacities decide as the materials' do).
  const bool table =
      (opp || fixed) &&
      ((s.slots == 1 && (p.fusion == VF_FUSION_PF_OPP || p.fusion == VF_FUSION_MF_OPP ||
                         p.fusion == VF_FUSION_CF_OPP)) ||
       ((p.fusion == VF_FUSION_PF_OPP || p.fusion == VF_FUSION_MF_OPP ||
         p.fusion == VF_FUSION_CF_OPP) &&
        per_slot));
  // The MPP methods (common/packet_mix.h) under max, proportional or fixed weights, and
  // P&GF-OPP under max, proportional or a fixed slot, each channel with its own gradient.
  const bool mpp = p.fusion == VF_FUSION_PF_MPP || p.fusion == VF_FUSION_PGF_MPP ||
                   p.fusion == VF_FUSION_MF_MPP || p.fusion == VF_FUSION_SF_MPP ||
                   p.fusion == VF_FUSION_CF_MPP;
  const bool mix =
      ((mpp && (opp || fixed)) || (p.fusion == VF_FUSION_PGF_OPP && (opp || fixed))) && per_slot;
  // The first paper's modes over the visible materials: the volume or its iso-surfaces.
  const bool materials = p.fusion == VF_FUSION_COMPOSED || p.fusion == VF_FUSION_GRADIENT ||
                         p.fusion == VF_FUSION_CLASS || p.fusion == VF_FUSION_ISO;
  bool own_axes = true;  // on their own grids, every slot's axes longer than one voxel too
  for (int k = 0; p.own_grids && k < s.slots; ++k)
    for (int a = 0; a < 3; ++a) own_axes = own_axes && p.own_dims[k][a] > 1;
  const bool fits = (table || mix || materials) && own_axes && !images &&
                    nvox < (size_t(1) << 31) && p.dims[0] > 1 && p.dims[1] > 1 && p.dims[2] > 1;
  if (!fits || st.packet == 0) return 0;
  if (st.packet < 0) return d.type == "cpu" ? 16 : 0;
  return st.packet == 8 ? 8 : 16;
}

std::string packet_options(const Setup& s, int packet) {
  std::string o = "-D VF_PACKET=" + std::to_string(packet) + shading_options(s.params);
  // With one slot the OPP table methods are one pipeline, PF-OPP's; with more, CF-OPP is
  // MF-OPP's (packet_rays), except under rules that read its shaded colours.
  const int f = s.params.fusion;
  const bool opp_table = f == VF_FUSION_PF_OPP || f == VF_FUSION_MF_OPP || f == VF_FUSION_CF_OPP;
  const int fusion = !opp_table                            ? f
                     : s.slots == 1                        ? VF_FUSION_PF_OPP
                     : f == VF_FUSION_CF_OPP && !s.colours ? VF_FUSION_MF_OPP
                                                           : f;
  o += " -D VF_FUSION=" + std::to_string(fusion) + " -D VF_NPROPS=" + std::to_string(s.slots) +
       " -D VF_DECISION=" + std::to_string(s.params.decision);
  if (s.params.own_grids) o += " -D VF_OWN_GRIDS=1";
  if (s.params.surfaces) o += " -D VF_SURFACES=1";
  if (s.mags) o += " -D VF_PGF_MAGS=1";
  if (s.voids) o += " -D VF_VOIDS=1";
  if (s.colours) o += " -D VF_DECISION_COLOURS=1";
  if (s.grads > 0 && s.params.grad_field == VF_GFIELD_NORM) o += " -D VF_GRAD_NORM=1";
  if (s.otf) {  // the gradients' method on the fly (the field follows from the fusion)
    o += " -D VF_GRAD_OTF=1";
    if (s.params.grad_method != VF_GRAD_SOBEL)
      o += " -D VF_GRAD_METHOD=" + std::to_string(s.params.grad_method);
  }
  if (s.params.decision == VF_DECISION_RANGES)
    o += " -D VF_RANGE_RULES=" + std::to_string(s.params.range_rules) +
         " -D VF_RANGE_TERMS=" + std::to_string(s.params.range_terms);
  return o;
}

cl::Kernel packet_kernel(Device& device, const Setup& s, int packet) {
  return setup_kernel(device, s, "raycast_packet.cl", "raycast_packet", packet_options(s, packet));
}

std::vector<float> packet_table(const Setup& s) {
  // The slots' tables, then the study's own (PF-MPP's) as planar slot `slots`.
  const int slots = std::max(1, s.slots);
  std::vector<float> planar(size_t(slots + 1) * 4 * VF_TF_SIZE);
  for (int k = 0; k <= slots; ++k) {
    const int from = k < slots ? k : VF_TF_GLOBAL;
    for (int e = 0; e < VF_TF_SIZE; ++e)
      for (int c = 0; c < 4; ++c)
        planar[(size_t(k) * 4 + c) * VF_TF_SIZE + e] =
            s.tf[(size_t(from) * VF_TF_SIZE + e) * 4 + c];
  }
  return planar;
}

}  // namespace voxfuse::render_detail
