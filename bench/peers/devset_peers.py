"""Peers on the classification development set's voxels, beside bench/devset.py: ANTs Atropos
(antspyx) and scikit-learn's GaussianMixture.

Atropos runs with the interpreter of the virtual environment bench/peers/setup_atropos.sh
makes (antspyx from PyPI; Debian has no package), scikit-learn with Debian's:

    bench/peers/setup_atropos.sh            # once: build/peers-venv with antspyx 0.6.3
    build/peers-venv/bin/python bench/peers/devset_peers.py --peer atropos [--quick] [--threads N]
    /usr/bin/python3 bench/peers/devset_peers.py --peer sklearn [--quick] [--only sri24,ms,brats2013]

Calls (the ones a user would make):
    ants.atropos(a=channels, x=mask, i='Kmeans[K]', m='[MRF,1x1x1]', c='[5,0]')
with MRF 0 (none) and 0.1, K = 3 on SRI24 (mask = tissues > 0), K = 4 and 5 on the patients;
    sklearn.mixture.GaussianMixture(K, covariance_type='full', random_state=0).fit(voxels)
(its defaults otherwise: one k-means start) on the same in-mask voxels (mrf is reported as
null for it).
SRI24 classes are ordered by their T1 mean (CSF < GM < WM), as voxfuse orders them; on the
patients the brightest-FLAIR class is scored against the expert mask. Degraded SRI24 volumes
are the ones bench/devset.py wrote (common.py degrade), read from its --work folder.
Prints one JSON object; each row has the fit's wall time on ITK's N threads.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import common  # noqa: E402


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def dice(a, b):
    s = a.sum() + b.sum()
    return 1.0 if s == 0 else float(2.0 * np.logical_and(a, b).sum() / s)


def fit_sklearn(channels, mask, k):
    from sklearn.mixture import GaussianMixture
    x = np.stack([c[mask] for c in channels], axis=1).astype(np.float64)
    t0 = time.time()
    labels = GaussianMixture(k, covariance_type="full", random_state=0).fit(x).predict(x)
    seg = np.zeros(mask.shape, np.int64)
    seg[mask] = labels + 1
    return seg, time.time() - t0


def fit(ants, channels, mask, k, mrf):
    if ants is None:
        return fit_sklearn(channels, mask, k)
    imgs = [ants.from_numpy(c.astype(np.float32)) for c in channels]
    m = ants.from_numpy(mask.astype(np.float32))
    t0 = time.time()
    seg = ants.atropos(a=imgs if len(imgs) > 1 else imgs[0], x=m, i="Kmeans[%d]" % k,
                       m="[%g,1x1x1]" % mrf, c="[5,0]")
    return seg["segmentation"].numpy().astype(np.int64), time.time() - t0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--work", default=os.path.join(HERE, "..", "..", "build", "devset"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--only", default="sri24,ms,brats2013")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--peer", choices=["atropos", "sklearn"], default="atropos")
    ap.add_argument("--record", action="store_true",
                    help="also add the rows to bench/results/devset.json")
    args = ap.parse_args()
    os.environ["ITK_GLOBAL_DEFAULT_NUMBER_OF_THREADS"] = str(args.threads)
    for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(v, str(args.threads))
    if args.peer == "atropos":
        import ants
        peer = "ANTs Atropos (antspyx %s)" % ants.__version__
    else:
        import sklearn
        ants = None
        peer = "scikit-learn %s GaussianMixture (full)" % sklearn.__version__
    tag = args.peer
    rows = []
    data = common.DATA
    if "sri24" in args.only:
        truth_path = os.path.join(data, "sri24", "tissues.nii.gz")
        levels = [(0, 0), (3, 20), (9, 30)]
        for noise, bias in levels:
            if noise == 0:
                paths = [os.path.join(data, "sri24", c + ".nii.gz") for c in common.SRI24_CHANNELS]
            else:
                folder = os.path.join(args.work, "sri24_n%g_b%g_s1" % (noise, bias))
                paths = [os.path.join(folder, c + ".nii.gz") for c in common.SRI24_CHANNELS]
                if not os.path.exists(paths[-1]):
                    log("%s: %s missing (run bench/devset.py first)" % (tag, folder))
                    continue
            channels, truth, mask = common.load_study(paths, truth_path)
            for mrf in ([None] if ants is None else [0.1] if args.quick else [0.0, 0.1]):
                seg, secs = fit(ants, channels, mask, 3, mrf)
                # Order the classes by their T1 mean, as voxfuse does.
                means = [channels[0][seg == k].mean() for k in (1, 2, 3)]
                rank = {k + 1: r + 1 for r, k in enumerate(np.argsort(means))}
                lab = np.vectorize(lambda v: rank.get(v, 0))(seg)
                d = [dice(lab[mask] == k, truth[mask] == k) for k in (1, 2, 3)]
                row = {"case": "sri24", "noise_pct": noise, "bias_pct": bias, "mrf": mrf,
                       "channels": "T1+PD+T2", "dice": [round(x, 4) for x in d],
                       "mean_dice": round(float(np.mean(d)), 4), "seconds": round(secs, 1),
                       "threads": args.threads}
                log(tag + ":", json.dumps(row))
                rows.append(row)
    patients = []
    if "ms" in args.only:
        d = os.path.join(data, "open_ms_patient26")
        name = "_N4_noneck_reduced_winsor_regtoFLAIR_brain_N4_regtoMNI.nii.gz"
        chans = [os.path.join(d, c + name) for c in ("T1", "T2", "FLAIR", "T1POST")]
        gold = os.path.join(d, "GOLD_STANDARD_N4_noneck_reduced_winsor_regtoFLAIR_regtoMNI.nii.gz")
        patients.append(("ms_patient26", chans, None, gold, 2))
    if "brats2013" in args.only:
        base = os.path.join(data, "brats2013_train")
        for p in sorted(os.listdir(base)):
            d = os.path.join(base, p)
            patients.append(("brats2013_" + p, [os.path.join(d, "Flair_subtrMeanDivStd.nii.gz"),
                                                 os.path.join(d, "T1c_subtrMeanDivStd.nii.gz")],
                             os.path.join(d, "brainmask.nii.gz"),
                             os.path.join(d, "OTMultiClass.nii.gz"), 0))
    for case, paths, mask_path, truth_path, flair in patients:
        channels = [common.load_volume(p) for p in paths]
        if mask_path:
            mask = common.load_volume(mask_path) > 0.5
        else:  # voxfuse's default: any channel non-zero
            mask = np.any([c != 0 for c in channels], axis=0)
        truth = common.load_volume(truth_path) > 0.5
        for k in ([5] if args.quick else [4, 5]):
            mrf = None if ants is None else 0.1
            seg, secs = fit(ants, channels, mask, k, mrf)
            means = [channels[flair][seg == c].mean() if (seg == c).any() else -np.inf
                     for c in range(1, k + 1)]
            cls = int(np.argmax(means)) + 1
            pred = seg == cls
            tp = np.logical_and(pred, truth).sum()
            row = {"case": case, "classes": k, "mrf": mrf, "dice": round(dice(pred, truth), 4),
                   "recall": round(float(tp / max(truth.sum(), 1)), 4),
                   "precision": round(float(tp / max(pred.sum(), 1)), 4),
                   "seconds": round(secs, 1), "threads": args.threads}
            log(tag + ":", json.dumps(row))
            rows.append(row)
    if args.record:
        common.record_run(os.path.join(HERE, "..", "results", "devset.json"), peer, rows)
    print(json.dumps({"peer": peer, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
