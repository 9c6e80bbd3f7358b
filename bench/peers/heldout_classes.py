#!/usr/bin/python3
"""A candidate rule for `--classes auto`, tried with scikit-learn: the K whose mixture gives
the largest log-likelihood per voxel on a second, disjoint subsample (held-out likelihood,
the cross-validated choice of K).

The cases of bench/peers/entropy_merge.py (SRI24 three channels and T1 alone, clean and
degraded by common.degrade at 3 % / 20 % and 9 % / 30 %, seed 1; the MS patient; the two
BRATS 2013 patients): z-scored masked voxels, two disjoint 60,000-voxel subsamples (seed 1),
GaussianMixture(K, diag and full, n_init=2) for K = 2..8 fitted on the first, the mean
log-likelihood of the second. Prints per case and covariance the held-out K and the
log-likelihood at each K (nats per voxel).

Usage: /usr/bin/python3 bench/peers/heldout_classes.py
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from entropy_merge import cases  # noqa: E402


def main():
    from sklearn.mixture import GaussianMixture
    rng = np.random.default_rng(1)
    for name, channels, mask in cases():
        x = np.stack([c[mask] for c in channels], 1).astype(np.float64)
        x = (x - x.mean(0)) / x.std(0)
        pick = rng.choice(len(x), 120000, replace=False)
        fit_on, test_on = x[pick[:60000]], x[pick[60000:]]
        for cov in ("diag", "full"):
            ll = {k: GaussianMixture(k, covariance_type=cov, n_init=2, random_state=0)
                  .fit(fit_on).score(test_on) for k in range(2, 9)}
            best = max(ll, key=ll.get)
            print("%-16s %-4s held-out K %d, log-likelihood by K: %s" %
                  (name, cov, best, " ".join("%d:%.3f" % (k, ll[k]) for k in sorted(ll))),
                  flush=True)


if __name__ == "__main__":
    main()
