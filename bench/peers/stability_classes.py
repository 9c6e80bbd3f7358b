#!/usr/bin/python3
"""A candidate rule for `--classes auto`, tried with scikit-learn: the K whose clustering is
reproducible under resampling (stability; Lange, Roth, Braun, Buhmann, "Stability-based
validation of clustering solutions", Neural Comput. 16(6), 2004; Ben-Hur, Elisseeff, Guyon,
"A stability based method for discovering structure in clustered data", PSB 2002).

The cases of bench/peers/entropy_merge.py (SRI24 three channels and T1 alone, clean and
degraded by common.degrade at 3 % / 20 % and 9 % / 30 %, seed 1; the MS patient; the two
BRATS 2013 patients): z-scored masked voxels, a common evaluation set C of 30,000 voxels
(seed 1) and, for each of 10 repetitions r, two further disjoint 30,000-voxel subsamples A and
B drawn from the rest. GaussianMixture(K, diag and full, n_init=1, random_state 2r on A and
2r + 1 on B) for K = 2..8; both fits label C, and the two labelings are compared by
  ARI  the adjusted Rand index (sklearn.metrics.adjusted_rand_score; 0 for chance, 1 equal);
  NS   Lange et al.'s normalised instability: the disagreement after the best one-to-one
       matching of the labels (scipy linear_sum_assignment), divided by the same disagreement
       of the two labelings with their labels randomly permuted over C (same cluster sizes,
       mean of 5 permutations); 0 perfectly stable, about 1 no better than chance.
Prints per case and covariance the K each reading picks and, at each K, the mean and min ARI
over the repetitions and the mean NS. Readings: "ari>=t" the largest K whose mean ARI >= t;
"run>=t" the last K of the unbroken run from K = 2 with mean ARI >= t (0 if K = 2 fails);
"ns" the K >= 3 with the smallest mean NS.

Usage: /usr/bin/python3 bench/peers/stability_classes.py
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from entropy_merge import cases  # noqa: E402

N = 30000
REPS = 10
KS = range(2, 9)
THRESHOLDS = (0.9, 0.8)


def disagreement(a, b, k):
    """Fraction of voxels whose labels differ after the best one-to-one matching."""
    from scipy.optimize import linear_sum_assignment
    m = np.zeros((k, k))
    np.add.at(m, (a, b), 1)
    i, j = linear_sum_assignment(-m)
    return 1.0 - m[i, j].sum() / len(a)


def normalised_instability(a, b, k, rng):
    d = disagreement(a, b, k)
    base = np.mean([disagreement(rng.permutation(a), rng.permutation(b), k) for _ in range(5)])
    return d / base


def readings(ari, ns):
    out = []
    for t in THRESHOLDS:
        above = [k for k in KS if ari[k].mean() >= t]
        run = 0
        for k in KS:
            if ari[k].mean() < t:
                break
            run = k
        out.append("ari>=%.1f:%d run>=%.1f:%d" % (t, max(above) if above else 0, t, run))
    out.append("ns:%d" % min((k for k in KS if k >= 3), key=lambda k: ns[k].mean()))
    return " ".join(out)


def main():
    from sklearn.metrics import adjusted_rand_score
    from sklearn.mixture import GaussianMixture
    t0 = time.time()
    rng = np.random.default_rng(1)
    for name, channels, mask in cases():
        x = np.stack([c[mask] for c in channels], 1).astype(np.float64)
        x = (x - x.mean(0)) / x.std(0)
        pick = rng.permutation(len(x))
        test_on, rest = x[pick[:N]], pick[N:]
        pairs = []
        for _ in range(REPS):
            ab = rng.choice(rest, 2 * N, replace=False)
            pairs.append((x[ab[:N]], x[ab[N:]]))
        for cov in ("diag", "full"):
            ari = {k: np.zeros(REPS) for k in KS}
            ns = {k: np.zeros(REPS) for k in KS}
            for k in KS:
                for r, (a, b) in enumerate(pairs):
                    la = GaussianMixture(k, covariance_type=cov, n_init=1,
                                         random_state=2 * r).fit(a).predict(test_on)
                    lb = GaussianMixture(k, covariance_type=cov, n_init=1,
                                         random_state=2 * r + 1).fit(b).predict(test_on)
                    ari[k][r] = adjusted_rand_score(la, lb)
                    ns[k][r] = normalised_instability(la, lb, k, rng)
            print("%-16s %-4s %s | ARI mean/min, NS by K: %s  [%.0f s]" %
                  (name, cov, readings(ari, ns),
                   " ".join("%d:%.3f/%.3f,%.2f" % (k, ari[k].mean(), ari[k].min(), ns[k].mean())
                            for k in KS), time.time() - t0), flush=True)


if __name__ == "__main__":
    main()
