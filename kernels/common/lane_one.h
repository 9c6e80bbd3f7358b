/* voxfuse: expanded at every inclusion */
/* One lane (float): the lane macros of common/lane_ops.h for the one-ray kernels and the C++
   references. Undone by lane_end.h. */
#define VF_LF float
#define VF_LI vf_int
#define VF_L(name) vf_##name
#define VF_LT(name) Vf##name
#define VF_LSEL(a, b, m) ((m) ? (b) : (a))
#define VF_LNOT(m) (!(m))
#define VF_LANY(m) (m)
#define VF_LCVT_F(x) ((float)(x))
#define VF_LCVT_I(x) ((vf_int)(x))
#define VF_LAS_F(x) vf_as_float(x)
#define VF_LAS_I(x) vf_as_int(x)
#define VF_LFIRST(x) (x)
