#!/usr/bin/python3
"""A candidate rule for `--classes auto`, tried with scikit-learn: merge the components of
the BIC-chosen mixture by entropy (Baudry, Raftery, Celeux, Lo, Gottardo, "Combining mixture
components for clustering", J. Comput. Graph. Stat. 19(2), 2010) and look for an elbow in
the posteriors' entropy against the number of clusters.

For each case (SRI24 three channels and T1 alone, clean and degraded by common.degrade at
3 % / 20 % and 9 % / 30 %, seed 1; the MS patient; the two BRATS 2013 patients): z-scored
masked voxels, a 60,000-voxel subsample (seed 1), GaussianMixture(K, diag, n_init=2) for
K = 2..8, the smallest BIC's fit, then pairs merged greedily by the largest entropy
decrease. Prints per case the BIC's K and the mean entropy (nats per voxel) at each number
of clusters.

Usage: /usr/bin/python3 bench/peers/entropy_merge.py
"""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def cases():
    s, _, m = common.load_sri24()
    yield "sri24-3ch clean", s, m
    yield "sri24-t1 clean", s[:1], m
    for n, b in ((3, 20), (9, 30)):
        d = common.degrade(s, m, n, b, 1)
        yield "sri24-3ch %d/%d" % (n, b), d, m
        yield "sri24-t1 %d/%d" % (n, b), d[:1], m
    ms = os.path.join(common.DATA, "open_ms_patient26")
    sfx = "_N4_noneck_reduced_winsor_regtoFLAIR_brain_N4_regtoMNI.nii.gz"
    c = [common.load_volume(os.path.join(ms, x + sfx)) for x in ("T1", "T2", "FLAIR", "T1POST")]
    yield "ms patient26", c, c[0] != 0
    for p in ("pat0005", "pat0006"):
        b = os.path.join(common.DATA, "brats2013_train", "brats_2013_%s_1" % p)
        c = [common.load_volume(os.path.join(b, x + "_subtrMeanDivStd.nii.gz"))
             for x in ("Flair", "T1c")]
        yield "brats " + p, c, common.load_volume(os.path.join(b, "brainmask.nii.gz")) > 0.5


def xlogx(t):
    return np.where(t > 0, t * np.log(np.clip(t, 1e-300, 1)), 0.0)


def merge_path(t):
    """Mean entropy of the posteriors t (voxels x K) at K, K - 1, ..., 1 clusters."""
    out = [(t.shape[1], -xlogx(t).sum() / len(t))]
    while t.shape[1] > 1:
        best = None
        for i in range(t.shape[1]):
            for j in range(i + 1, t.shape[1]):
                gain = (xlogx(t[:, i] + t[:, j]) - xlogx(t[:, i]) - xlogx(t[:, j])).sum()
                if best is None or gain > best[0]:
                    best = (gain, i, j)
        _, i, j = best
        keep = [k for k in range(t.shape[1]) if k not in (i, j)]
        t = np.column_stack([t[:, k] for k in keep] + [t[:, i] + t[:, j]])
        out.append((t.shape[1], -xlogx(t).sum() / len(t)))
    return out


def main():
    from sklearn.mixture import GaussianMixture
    rng = np.random.default_rng(1)
    for name, channels, mask in cases():
        x = np.stack([c[mask] for c in channels], 1).astype(np.float64)
        x = (x - x.mean(0)) / x.std(0)
        x = x[rng.choice(len(x), 60000, replace=False)]
        fits = {k: GaussianMixture(k, covariance_type="diag", n_init=2, random_state=0).fit(x)
                for k in range(2, 9)}
        k = min(fits, key=lambda k: fits[k].bic(x))
        path = merge_path(fits[k].predict_proba(x))
        print("%-16s BIC K %d, entropy by clusters: %s" %
              (name, k, " ".join("%d:%.3f" % kh for kh in path)), flush=True)


if __name__ == "__main__":
    main()
