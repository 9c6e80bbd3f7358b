/* The per-sample pipelines, one row each: the first paper's three transfer functions over
   tissue probabilities, the second paper's nine fusion methods over channels (docs/fusion.md's
   table) and the iso-surfaces. Pure preprocessor, included by the kernels (their -D VF_FUSION
   id and #error on an unknown one), the host (voxfuse::Fusion, names, checks: host/render/
   render_options.cpp, which static_asserts the rows) and the scalar reference.

   X(ID, Enum, name, objects, combine, key, reads, grads, study_tf)
     ID       VF_FUSION_<ID> is the id passed to the kernels as -D VF_FUSION=id
     Enum     voxfuse::Fusion::<Enum>
     name     the CLI's and scenes' name (parsed case-insensitively, '-', '_', '&' optional)
     objects  VF_FO_MATERIALS: probability volumes and materials C_k, alpha_k;
              VF_FO_CHANNELS: channels through their own 1D transfer functions
     combine  VF_FC_NONE (no decision), VF_FC_OPP (one index) or VF_FC_MPP (weights)
     key      what the max and proportional decisions compare (VF_FK_*)
     reads    what a user decision (expression, range table) may read: VF_RD_* bits
     grads    VF_FG_NONE: no gradient volumes (iso: normals of p_k on the fly);
              VF_FG_LIT: one per slot (the density's one in material modes) when lit;
              VF_FG_ALWAYS: also unlit (Eq. 8's |G|, P&GF's decision on |g|)
     study_tf 1: the fused property goes through the study's own table VF_TF_GLOBAL */
#ifndef VOXFUSE_FUSION_TABLE_H
#define VOXFUSE_FUSION_TABLE_H

#define VF_FO_MATERIALS 0
#define VF_FO_CHANNELS 1
#define VF_FC_NONE 0
#define VF_FC_OPP 1
#define VF_FC_MPP 2
#define VF_FK_NONE 0   /* no decision */
#define VF_FK_VALUE 1  /* the properties v_i */
#define VF_FK_GRAD 2   /* the gradient magnitudes |g_i| */
#define VF_FK_ALPHA 3  /* the materials' opacities */
#define VF_FK_SHADED 4 /* the shaded colours' opacities */
/* Equal to voxfuse::DecisionInputKind's bits (static_asserted on the host). */
#define VF_RD_P 1  /* properties p1..pn */
#define VF_RD_G 2  /* gradient magnitudes g1..gn */
#define VF_RD_M 4  /* material indices m1..mn */
#define VF_RD_A 8  /* opacities a1..an */
#define VF_RD_C 16 /* colour channels red1..bluen */
#define VF_RD_MATERIALS (VF_RD_P | VF_RD_M | VF_RD_A | VF_RD_C)
#define VF_FG_NONE 0
#define VF_FG_LIT 1
#define VF_FG_ALWAYS 2

/* The ids; the first paper's three volume modes come first (0..VF_FUSION_CLASS), which the
   kernels test with one comparison. */
#define VF_FUSION_COMPOSED 0
#define VF_FUSION_GRADIENT 1
#define VF_FUSION_CLASS 2
#define VF_FUSION_PF_OPP 3
#define VF_FUSION_PF_MPP 4
#define VF_FUSION_PGF_OPP 5
#define VF_FUSION_PGF_MPP 6
#define VF_FUSION_MF_OPP 7
#define VF_FUSION_MF_MPP 8
#define VF_FUSION_SF_MPP 9
#define VF_FUSION_CF_OPP 10
#define VF_FUSION_CF_MPP 11
#define VF_FUSION_ISO 12
#define VF_FUSION_COUNT 13

/* clang-format off */
#define VF_FUSION_TABLE(X) \
  /* first paper, section 4.3: Eq. 7, Eqs. 8-9, Eq. 6 (common/fusion.h) */ \
  X(COMPOSED, Composed,        "composed", VF_FO_MATERIALS, VF_FC_NONE, VF_FK_NONE,   0, VF_FG_LIT,    0) \
  X(GRADIENT, GradientOpacity, "gradient", VF_FO_MATERIALS, VF_FC_NONE, VF_FK_NONE,   0, VF_FG_ALWAYS, 0) \
  X(CLASS,    ClassDecision,   "class",    VF_FO_MATERIALS, VF_FC_NONE, VF_FK_NONE,   0, VF_FG_LIT,    0) \
  /* second paper, section 2 (common/fusion_methods.h) */ \
  X(PF_OPP,   PF_OPP,          "PF-OPP",   VF_FO_CHANNELS,  VF_FC_OPP,  VF_FK_VALUE,  VF_RD_P | VF_RD_M, VF_FG_LIT, 0) \
  X(PF_MPP,   PF_MPP,          "PF-MPP",   VF_FO_CHANNELS,  VF_FC_MPP,  VF_FK_VALUE,  VF_RD_P | VF_RD_M, VF_FG_LIT, 1) \
  X(PGF_OPP,  PGF_OPP,         "P&GF-OPP", VF_FO_CHANNELS,  VF_FC_OPP,  VF_FK_GRAD,   VF_RD_P | VF_RD_G | VF_RD_M, VF_FG_ALWAYS, 0) \
  X(PGF_MPP,  PGF_MPP,         "P&GF-MPP", VF_FO_CHANNELS,  VF_FC_MPP,  VF_FK_GRAD,   VF_RD_P | VF_RD_G | VF_RD_M, VF_FG_ALWAYS, 1) \
  X(MF_OPP,   MF_OPP,          "MF-OPP",   VF_FO_CHANNELS,  VF_FC_OPP,  VF_FK_ALPHA,  VF_RD_MATERIALS, VF_FG_LIT, 0) \
  X(MF_MPP,   MF_MPP,          "MF-MPP",   VF_FO_CHANNELS,  VF_FC_MPP,  VF_FK_ALPHA,  VF_RD_MATERIALS, VF_FG_LIT, 0) \
  X(SF_MPP,   SF_MPP,          "SF-MPP",   VF_FO_CHANNELS,  VF_FC_MPP,  VF_FK_ALPHA,  VF_RD_MATERIALS, VF_FG_LIT, 0) \
  X(CF_OPP,   CF_OPP,          "CF-OPP",   VF_FO_CHANNELS,  VF_FC_OPP,  VF_FK_SHADED, VF_RD_MATERIALS, VF_FG_LIT, 0) \
  X(CF_MPP,   CF_MPP,          "CF-MPP",   VF_FO_CHANNELS,  VF_FC_MPP,  VF_FK_SHADED, VF_RD_MATERIALS, VF_FG_LIT, 0) \
  /* first paper, Fig. 5: the materials' surfaces p_k = iso (common/iso.h) */ \
  X(ISO,      Iso,             "iso",      VF_FO_MATERIALS, VF_FC_NONE, VF_FK_NONE,   0, VF_FG_NONE,   0)
/* clang-format on */

/* For a kernel's #if: whether -D VF_FUSION names a row (`#if !VF_FUSION_KNOWN` -> #error). */
#define VF_FUSION_ROW_IS(ID, ...) || VF_FUSION == VF_FUSION_##ID
#define VF_FUSION_KNOWN (0 VF_FUSION_TABLE(VF_FUSION_ROW_IS))

#endif
