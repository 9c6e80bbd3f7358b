/* voxfuse: expanded at every inclusion */
/* Undoes lane_one.h / lane_packet.h. */
#undef VF_LF
#undef VF_LI
#undef VF_L
#undef VF_LT
#undef VF_LSEL
#undef VF_LNOT
#undef VF_LANY
#undef VF_LCVT_F
#undef VF_LCVT_I
#undef VF_LAS_F
#undef VF_LAS_I
#undef VF_LFIRST
