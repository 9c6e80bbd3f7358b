/* The packet kernel's compile options (kernels/raycast_packet.cl): their defaults, the checks
   that refuse a pipeline it does not serve (an unknown id is a build error, never a silent
   PF-OPP), what they imply, then the lanes (common/lanes.h). */
#ifndef VOXFUSE_PACKET_CONFIG_H
#define VOXFUSE_PACKET_CONFIG_H

#ifndef VF_NPROPS
#define VF_NPROPS 1
#endif
#ifndef VF_GRAD_NORM
#define VF_GRAD_NORM 0
#endif
#ifndef VF_VOIDS
#define VF_VOIDS 0
#endif
#ifndef VF_GRAD_OTF
#define VF_GRAD_OTF 0
#endif
#ifndef VF_DECISION_COLOURS /* a range table or expression reads the materials' colours */
#define VF_DECISION_COLOURS 0
#endif
#ifndef VF_GRAD_METHOD
#define VF_GRAD_METHOD 0
#endif
/* An emitted decision expression (prepended by the host) calls these lanes' helpers. */
#define VF_X(name) vfp_x_##name
#define VF_XF(x) ((vfloat)(x))
#include "occupancy.h"
#include "raycast_shared.h"
#ifndef VF_GRAD_FIELD /* on the fly: the density in the first paper's modes, else per channel */
#define VF_GRAD_FIELD                                 \
  (VF_GRAD_NORM                   ? VF_GFIELD_NORM    \
   : VF_FUSION <= VF_FUSION_CLASS ? VF_GFIELD_DENSITY \
                                  : VF_GFIELD_CHANNELS)
#endif
#if VF_GRAD_OTF
#include "gradient.h"
#endif
/* The pipelines served (host/render/raycast/raycast_packet.cpp picks them); any other id is an
   error, not a silent PF-OPP. CF-OPP is MF-OPP's pipeline but where its rules read the
   pipelines' shaded colours (-D VF_DECISION_COLOURS=1). */
#if !defined(VF_FUSION) || !(VF_FUSION == VF_FUSION_COMPOSED || VF_FUSION == VF_FUSION_GRADIENT || \
                             VF_FUSION == VF_FUSION_CLASS || VF_FUSION == VF_FUSION_PF_OPP ||      \
                             VF_FUSION == VF_FUSION_MF_OPP || VF_FUSION == VF_FUSION_PF_MPP ||     \
                             VF_FUSION == VF_FUSION_MF_MPP || VF_FUSION == VF_FUSION_SF_MPP ||     \
                             VF_FUSION == VF_FUSION_CF_MPP || VF_FUSION == VF_FUSION_PGF_OPP ||    \
                             VF_FUSION == VF_FUSION_PGF_MPP || VF_FUSION == VF_FUSION_ISO ||       \
                             (VF_FUSION == VF_FUSION_CF_OPP && VF_DECISION_COLOURS))
#error "VF_FUSION: the packet kernel serves the material modes, iso and the channel methods"
#endif
#if defined(VF_DECISION) && (VF_DECISION < VF_DECISION_MAX || VF_DECISION > VF_DECISION_RANGES)
#error "VF_DECISION: not a decision id (common/raycast_shared.h VF_DECISION_*)"
#endif
#if defined(VF_DECISION) && VF_DECISION == VF_DECISION_EXPR && !defined(VF_EXPR_OPP) && \
    !defined(VF_EXPR_MPP)
#error "VF_DECISION: an expression decision without its generated VF_EXPR_OPP or VF_EXPR_MPP"
#endif
#define VF_MATERIALS (VF_FUSION <= VF_FUSION_CLASS) /* the first paper's modes */
#define VF_ISO (VF_FUSION == VF_FUSION_ISO)
#define VF_PGF (VF_FUSION == VF_FUSION_PGF_OPP || VF_FUSION == VF_FUSION_PGF_MPP)
/* the MPP methods, P&GF-OPP and CF-OPP under colour rules: common/packet_mix.h's mixes */
#define VF_CHANNEL_MIX                                                         \
  (VF_FUSION == VF_FUSION_PF_MPP || VF_FUSION == VF_FUSION_MF_MPP ||           \
   VF_FUSION == VF_FUSION_SF_MPP || VF_FUSION == VF_FUSION_CF_MPP || VF_PGF || \
   VF_FUSION == VF_FUSION_CF_OPP)
/* the OPP methods among them (their expressions are VF_EXPR_OPP) */
#define VF_MIX_OPP (VF_FUSION == VF_FUSION_PGF_OPP || VF_FUSION == VF_FUSION_CF_OPP)
/* PF-OPP and MF-OPP (CF-OPP's too): one chosen slot's table (common/packet_tables.h) */
#define VF_TABLE_PIPELINE (!VF_MATERIALS && !VF_ISO && !VF_CHANNEL_MIX)
#ifndef VF_PGF_MAGS /* P&GF: every channel's |g| from one float4 volume (common/packet_mix.h) */
#define VF_PGF_MAGS 0
#endif
#if VF_OWN_GRIDS && (VF_MATERIALS || VF_ISO)
#error "VF_OWN_GRIDS: the channel methods only (the probabilities lie on one grid)"
#endif

#include "lanes.h"

#endif
