/* The decision functions' shared pieces (docs/fusion.md "Decision functions"), used by
   kernels/raycast.cl and the scalar C++ reference alike:
   - the helpers that code emitted from a decision expression calls (host/render/decision/
     decision_expr.cpp writes `VF_EXPR_OPP(P, G, A, C)` / `VF_EXPR_MPP(P, G, A, C, W)` over
     them,
     and the reference interprets the same tree with the same helpers, so both sides do the
     same float operations);
   - turning an OPP value into an index and MPP weights into normalised weights, NaN-safe;
   - the range table (the second paper's Eqs. 6-7): the first rule whose intervals all hold
     their inputs, else the default. */
#ifndef VOXFUSE_DECISION_H
#define VOXFUSE_DECISION_H

#include "raycast_shared.h"

/* The emitted expression's names (VF_X(lt), VF_XF(0.5f)): the one-lane helpers, unless the
   including kernel named its own (kernels/raycast_packet.cl's packets). */
#ifndef VF_X
#define VF_X(name) vf_x_##name
#define VF_XF(x) (x)
#endif

/* --- the expression helpers, its index and weights, the range table's rule: vf_x_*,
   vf_range_row (common/decision_lanes.h, one lane) --- */
/* clang-format off */
#include "lane_one.h"
#include "decision_lanes.h"
#include "lane_end.h"
/* clang-format on */

#endif
