"""Peer: scikit-learn GaussianMixture on SRI24, as a reference for voxfuse's GMM.

Model: GaussianMixture(n_components=3, covariance_type="full", random_state=0), everything
else at scikit-learn's defaults (init_params="kmeans" with one k-means run, max_iter=100,
tol=1e-3, reg_covar=1e-6), fitted on the raw in-mask intensities of SRI24 (mask =
tissues > 0) for T1 alone (spgr) and T1+PD+T2 (spgr, erly, late), at noise 0/5/10 % and
bias 0/30 % (degradation: see common.py). Clusters map to CSF/GM/WM by ascending T1 mean
(voxfuse's rule) and by the Hungarian best match; both Dice sets are reported.

--init-true-means passes means_init = the truth class means of the fitted (degraded) data.
scikit-learn still runs k-means for the initial responsibilities, so the initial weights and
covariances come from the k-means partition; only the means are replaced.

Timing: fit_time_s is GaussianMixture.fit() wall time (k-means init included);
fit_time_per_iter_s = fit_time_s / n_iter_; iter_time_s is the median of 3 measured EM
iterations (one _e_step + one _m_step, scikit-learn's loop body) on the fitted model, and
mvoxel_per_s_per_iter = voxels / 1e6 / iter_time_s. "synthetic" times EM iterations only, on
a 192^3 = 7,077,888-voxel, 3-channel, K=4 study (init_params="random_from_data", 1 EM step
as warm-up, then 3 timed steps; no Dice).

Usage:  /usr/bin/python3 bench/peers/sklearn_gmm.py [--quick] [--init-true-means]
        [--seed S] [--no-synthetic] [--float32] [--covariance full|diag]
        [--channel-set T1|T1+PD+T2]
        -> one JSON object on stdout, progress on stderr.
--quick: clean data only (noise 0, bias 0), T1 and T1+PD+T2, no synthetic study.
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


def em_iter_time(g, X, reps=3):
    """Median seconds of one EM iteration (scikit-learn's _e_step + _m_step) on model g."""
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        _, log_resp = g._e_step(X)
        g._m_step(X, log_resp)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def make_fit(init_true_means, covariance="full"):
    from sklearn.mixture import GaussianMixture

    def fit(X, true_means):
        kw = {"means_init": true_means} if init_true_means else {}
        g = GaussianMixture(n_components=3, covariance_type=covariance, random_state=0, **kw)
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")       # ConvergenceWarning is reported as a field
            g.fit(X)
        fit_s = time.perf_counter() - t
        labels = g.predict(X)
        first_means = g.means_[:, 0].copy()
        return {"labels": labels, "first_means": first_means, "n_iter": g.n_iter_,
                "converged": g.converged_, "fit_time_s": fit_s,
                "iter_time_s": em_iter_time(g, X)}
    return fit


def synthetic():
    from sklearn.mixture import GaussianMixture
    X = common.synthetic_study(192, 3)
    g = GaussianMixture(n_components=4, covariance_type="full", random_state=0,
                        init_params="random_from_data", max_iter=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g.fit(X)
    it = em_iter_time(g, X)
    return {"grid": [192, 192, 192], "voxels": X.shape[0], "channels": 3, "K": 4,
            "iter_time_s": round(it, 4), "mvoxel_per_s_per_iter": round(X.shape[0] / 1e6 / it, 3)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--init-true-means", action="store_true")
    ap.add_argument("--seed", type=int, default=1, help="noise seed (default 1)")
    ap.add_argument("--no-synthetic", action="store_true")
    ap.add_argument("--float32", action="store_true",
                    help="round degraded data to float32 (= the `common.py degrade` files)")
    ap.add_argument("--covariance", choices=["full", "diag"], default="full",
                    help="covariance_type (default full, scikit-learn's default)")
    ap.add_argument("--channel-set", choices=sorted(common.CHANNEL_SETS),
                    help="fit only this channel set (default: every set)")
    a = ap.parse_args()
    out = {"peer": "sklearn.mixture.GaussianMixture",
           "settings": {"n_components": 3, "covariance_type": a.covariance, "random_state": 0,
                        "init": "true_means" if a.init_true_means else "kmeans",
                        "max_iter": 100, "tol": 1e-3, "reg_covar": 1e-6},
           "versions": common.versions(), "threads": common.thread_info()}
    out.update(common.run_suite(make_fit(a.init_true_means, a.covariance), a.quick, a.seed,
                                None if a.no_synthetic else synthetic, a.float32,
                                sets=[a.channel_set] if a.channel_set else None))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
