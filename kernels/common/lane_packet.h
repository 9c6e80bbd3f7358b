/* voxfuse: expanded at every inclusion */
/* VF_PACKET lanes (vfloat, vint of common/lanes.h): the lane macros of common/lane_ops.h for
   the packet kernel. Undone by lane_end.h. */
#define VF_LF vfloat
#define VF_LI vint
#define VF_L(name) vfp_##name
#define VF_LT(name) Vfp##name
#define VF_LSEL(a, b, m) select(a, b, m)
#define VF_LNOT(m) (~(m))
#define VF_LANY(m) vfp_any(m)
#define VF_LCVT_F(x) vf_cvt_f(x)
#define VF_LCVT_I(x) vf_cvt_i(x)
#define VF_LAS_F(x) vf_as_f(x)
#define VF_LAS_I(x) vf_as_i(x)
#define VF_LFIRST(x) ((x).s0)
