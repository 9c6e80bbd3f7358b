/* The outlier (atypical-tissue) class of model outlier detection (Van Leemput et al., IEEE
   TMI 2001), shared by kernels/em_estep.cl and the host. Besides the K Gaussian tissue
   classes the mixture holds one class O of density
     f_O(x) = lambda * sigmoid(a (x_L - tau))
   lambda: the tissue Gaussians' density at Mahalanobis distance kappa from their means
   (averaged with the class weights), so a voxel is likelier atypical than typical where it
   lies further than about kappa from every tissue class; the sigmoid restricts O to voxels
   brighter on the lesion channel L than tau, the mean of the tissue class brightest on L
   (a = sharpness / that class's standard deviation on L): dark atypical voxels (partial
   volume with the background, necrosis) stay with the tissues. O takes part in the E-step
   like a tissue class, neighbourhood weighting included, so its posterior is 1 minus the
   voxel's typicality; the tissues' M-step statistics are then weighted by the typicality and
   a lesion does not pull the tissue Gaussians. O's own weight beta_O is its share of the
   posteriors.
   On the device O is the last class of the EmClass array: mean[L] = tau, the diagonal entry
   of chol_inv at L = a, log_norm = log lambda. */
#ifndef VOXFUSE_EM_OUTLIER_H
#define VOXFUSE_EM_OUTLIER_H

#include "em_shared.h"

/* Index of channel L's diagonal entry in the packed lower-triangular chol_inv. */
#define VF_OUTLIER_DIAG(L) ((L) * ((L) + 3) / 2)

/* log f_O(x) (+ log beta_O when with_beta) of the outlier class o (channel L):
   log sigmoid(z) = min(z, 0) - log(1 + exp(-|z|)), no overflow for any z. */
VF_FN vf_real vf_em_outlier_log(const vf_real* x, const VF_CONSTANT EmClass* o, vf_int L,
                                vf_int with_beta) {
  const vf_real z = o->chol_inv[VF_OUTLIER_DIAG(L)] * (x[L] - o->mean[L]);
  const vf_real ls = vf_em_min(z, 0.0f) - vf_log(1.0f + vf_exp(-vf_fabs(z)));
  return o->log_norm + ls + (with_beta ? o->log_beta : 0.0f);
}

#endif
