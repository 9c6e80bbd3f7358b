"""Peer baseline: scikit-learn KMeans on SRI24, same configurations and JSON as sklearn_gmm.py.

Model: KMeans(n_clusters=3, n_init=1, random_state=0), otherwise defaults (init="k-means++",
algorithm="lloyd", max_iter=300, tol=1e-4), on the raw in-mask intensities. n_init=1 so that
n_iter_ and the time per iteration belong to the one run that gives the labels. Clusters map
to CSF/GM/WM by ascending T1 centre (voxfuse's rule) and by the Hungarian best match.

Timing: fit_time_s is KMeans.fit() wall time (k-means++ seeding included);
fit_time_per_iter_s = fit_time_s / n_iter_; iter_time_s is one Lloyd iteration without the
per-fit overhead (input checks, seeding): see lloyd_iter_time(). "synthetic" does the same
on the 192^3, 3-channel study with K=4.
KMeans uses OpenMP threads (both cores when OMP_NUM_THREADS is unset).

Usage:  /usr/bin/python3 bench/peers/kmeans.py [--quick] [--seed S] [--no-synthetic] [--float32]
"""
import argparse
import json
import os
import statistics
import sys
import time
import warnings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def lloyd_iter_time(X, k, reps=5, extra=20):
    """Seconds per Lloyd iteration without scikit-learn's per-fit overhead (input checks,
    final relabelling). A deliberately poor, deterministic start, centres squeezed near the
    global mean (c0[j] = mean + (j - (k-1)/2) * 0.01 * sd), keeps Lloyd iterating; with
    tol=0: (min T(max_iter=1+extra) - min T(max_iter=1)) / (n_iter_ - 1), min over reps."""
    import numpy as np
    from sklearn.cluster import KMeans
    c0 = X.mean(0) + (np.arange(k)[:, None] - (k - 1) / 2.0) * 0.01 * X.std(0)

    def timed(max_iter):
        ts = []
        for _ in range(reps):
            km = KMeans(n_clusters=k, init=c0, n_init=1, max_iter=max_iter, tol=0.0)
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                km.fit(X)
            ts.append(time.perf_counter() - t)
        return min(ts), km.n_iter_

    t1, _ = timed(1)
    tn, n = timed(1 + extra)
    if n < 1 + extra:
        print("lloyd_iter_time: converged after %d iterations" % n, file=sys.stderr)
    return (tn - t1) / max(1, n - 1)


def fit(X, _true_means):
    from sklearn.cluster import KMeans
    km = KMeans(n_clusters=3, n_init=1, random_state=0)
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        km.fit(X)
    fit_s = time.perf_counter() - t
    return {"labels": km.labels_, "first_means": km.cluster_centers_[:, 0].copy(),
            "n_iter": km.n_iter_, "converged": km.n_iter_ < km.max_iter, "fit_time_s": fit_s,
            "iter_time_s": lloyd_iter_time(X, 3)}


def synthetic():
    X = common.synthetic_study(192, 3)
    it = lloyd_iter_time(X, 4)
    return {"grid": [192, 192, 192], "voxels": X.shape[0], "channels": 3, "K": 4,
            "iter_time_s": round(it, 4), "mvoxel_per_s_per_iter": round(X.shape[0] / 1e6 / it, 3)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seed", type=int, default=1, help="noise seed (default 1)")
    ap.add_argument("--no-synthetic", action="store_true")
    ap.add_argument("--float32", action="store_true",
                    help="round degraded data to float32 (= the `common.py degrade` files)")
    a = ap.parse_args()
    out = {"peer": "sklearn.cluster.KMeans",
           "settings": {"n_clusters": 3, "n_init": 1, "random_state": 0, "init": "k-means++",
                        "algorithm": "lloyd", "max_iter": 300, "tol": 1e-4},
           "versions": common.versions(), "threads": common.thread_info()}
    out.update(common.run_suite(fit, a.quick, a.seed,
                                None if a.no_synthetic else synthetic, a.float32))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
