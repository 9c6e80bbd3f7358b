"""Shared helpers for the peer comparisons (scikit-learn GMM, k-means) against voxfuse.

Run with Debian's interpreter only: /usr/bin/python3 (numpy, scipy, scikit-learn, nibabel
from apt). Nothing here depends on voxfuse; the C++ benchmark reproduces the degradation from
the formulas below, or reads the exact degraded volumes written by `common.py degrade`.

Conventions (all in double precision unless stated otherwise)
-------------------------------------------------------------
Grid and indices. A volume has NIfTI dims (nx, ny, nz); (i, j, k) are its NIfTI voxel
indices, i the fastest on disk. nibabel returns arrays indexed a[i, j, k], so numpy's C order
(k fastest) is NOT the on-disk order; it matters only for the noise draw order below.
SRI24's files are 240x240x155x1 and are squeezed to 3D.

Mask. mask = truth > 0 (SRI24 tissues: 0 bg, 1 CSF, 2 GM, 3 WM). Every statistic, fit and
Dice below uses in-mask voxels only.

Percentile (used for the noise level). For channel c, let v[0..N-1] be its N in-mask values
of the CLEAN channel, sorted ascending. Then
    h   = 0.99 * (N - 1)            (double multiply, N-1 converted to double)
    lo  = floor(h),  hi = min(lo + 1, N - 1),  t = h - lo
    P99 = v[lo] + t * (v[hi] - v[lo])
(numpy's default "linear" percentile, written out so its rounding is fixed.)

Bias field. For an axis of n voxels and index m:  u(m) = m / (n - 1)  (u = 0 when n == 1),
    cx[i] = cos(PI * u(i)),  cy[j] = cos(PI * u(j)),  cz[k] = cos(PI * u(k))
with PI = 3.141592653589793 (M_PI) and cos the C library's cos (glibc; computed here with
math.cos on the 1-D axes, so not numpy's SIMD cos). Then
    f(i,j,k) = ((cx[i] + cy[j]) + cz[k]) / 3.0        in [-1, 1], +-1 at opposite corners
    b(i,j,k) = 1.0 + (bias_pct / 100.0) * f(i,j,k)
The same field multiplies every channel. With bias_pct = 30 it spans 0.7..1.3 over the grid
(0.834..1.215 inside the SRI24 mask).

Degradation. For channel c (in the order given) and every in-mask voxel:
    sd_c  = (noise_pct / 100.0) * P99_c
    y     = x * b(i,j,k) + sd_c * z          z ~ N(0, 1)
Voxels outside the mask are left unchanged (0 in the skull-stripped SRI24). No clipping, no
rounding (float64). z comes from numpy.random.default_rng(seed).standard_normal(N) drawn once
per channel in channel order, assigned to the in-mask voxels in numpy C order of a[i, j, k]
(k fastest). C++ need not reproduce z: either draw its own N(0,1) (same distribution, other
realisation) or read the volumes `common.py degrade` writes. Because the draws go channel by
channel, T1 alone and T1 as the first of three channels get the same noise for one seed.
noise_pct = 0 adds nothing (z is not drawn); bias_pct = 0 multiplies by exactly 1.

Cluster -> label mapping. (a) "order" (what voxfuse uses): sort the K clusters by their mean
of the FIRST channel (T1) ascending and give them labels 1..K (CSF darkest < GM < WM on T1).
(b) "hungarian": the one-to-one assignment maximising the summed overlap (confusion-matrix
counts) with the truth labels 1..K (scipy linear_sum_assignment). Both are reported.

Dice per class l: 2 |P_l & T_l| / (|P_l| + |T_l|) over in-mask voxels (1.0 if both empty).
"""
import math
import json
import os
import sys
import time

import numpy as np

DATA = os.environ.get("VOXFUSE_DATA", os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                     "..", "..", "..", "shared", "data"))
SRI24 = os.path.join(DATA, "sri24")
SRI24_CHANNELS = ["spgr", "erly", "late"]  # T1, PD, T2
CLASS_NAMES = ["CSF", "GM", "WM"]


def load_volume(path):
    """One NIfTI volume as a float64 3-D array a[i, j, k] (scl_slope/inter applied)."""
    import nibabel as nib
    a = np.asarray(nib.load(path).get_fdata(dtype=np.float64))
    while a.ndim > 3 and a.shape[-1] == 1:
        a = a[..., 0]
    if a.ndim != 3:
        raise ValueError("%s: expected a 3-D volume, got shape %s" % (path, a.shape))
    return a


def load_study(paths, truth_path):
    """(channels, truth, mask): list of float64 3-D arrays, int truth labels, truth > 0."""
    channels = [load_volume(p) for p in paths]
    truth = np.rint(load_volume(truth_path)).astype(np.int64)
    for p, c in zip(paths, channels):
        if c.shape != truth.shape:
            raise ValueError("%s: grid %s differs from truth %s" % (p, c.shape, truth.shape))
    return channels, truth, truth > 0


def load_sri24(names=SRI24_CHANNELS, root=SRI24):
    """SRI24 channels by name ('spgr', 'erly', 'late'), truth (tissues) and mask."""
    if not os.path.isdir(root):
        raise FileNotFoundError("SRI24 data not found at %s (set VOXFUSE_DATA)" % root)
    return load_study([os.path.join(root, n + ".nii.gz") for n in names],
                      os.path.join(root, "tissues.nii.gz"))


def record_run(path, method, rows):
    """Adds (or replaces) the run `method` in the development-set results file `path`
    (bench/results/devset.json, drawn by bench/charts/devset.py), with the machine."""
    import datetime
    import platform
    doc = {"runs": []}
    if os.path.exists(path):
        with open(path) as f:
            doc = json.load(f)
    model = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as f:
            model = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    doc["machine"] = "%s, %d CPUs" % (model, os.cpu_count() or 0)
    doc["suite"] = {"date_utc": datetime.datetime.utcnow().strftime("%Y-%m-%dT%H:%M:%SZ"),
                    "cpus": os.cpu_count()}
    doc["runs"] = [r for r in doc["runs"] if r["method"] != method] + [
        {"method": method, "rows": rows}]
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=1)
    os.replace(tmp, path)


def percentile99(values):
    """P99 of a 1-D array by the explicit linear rule in the module docstring."""
    v = np.sort(np.asarray(values, dtype=np.float64))
    n = v.size
    h = 0.99 * float(n - 1)
    lo = int(math.floor(h))
    hi = min(lo + 1, n - 1)
    t = h - lo
    return float(v[lo] + t * (v[hi] - v[lo]))


def bias_field(shape, bias_pct):
    """b(i,j,k) = 1 + bias_pct/100 * ((cx[i] + cy[j]) + cz[k]) / 3 (see module docstring)."""
    axes = []
    for n in shape:
        axes.append(np.array([math.cos(math.pi * (m / (n - 1) if n > 1 else 0.0))
                              for m in range(n)], dtype=np.float64))
    cx, cy, cz = axes
    f = ((cx[:, None, None] + cy[None, :, None]) + cz[None, None, :]) / 3.0
    return 1.0 + (bias_pct / 100.0) * f


def degrade(channels, mask, noise_pct, bias_pct, seed):
    """Degraded copies of `channels` (float64), exactly as the module docstring states:
    y = x * b + (noise_pct/100 * P99_c) * z inside `mask`, x unchanged outside;
    z from numpy default_rng(seed), one standard_normal(N_mask) per channel in order."""
    rng = np.random.default_rng(seed)
    b = bias_field(mask.shape, bias_pct)[mask] if bias_pct != 0 else None
    out = []
    for x in channels:
        y = np.array(x, dtype=np.float64, copy=True)
        v = y[mask]
        sd = (noise_pct / 100.0) * percentile99(v)
        if b is not None:
            v = v * b
        if noise_pct != 0:
            v = v + sd * rng.standard_normal(v.size)
        y[mask] = v
        out.append(y)
    return out


def features(channels, mask):
    """(N, C) float64 matrix of in-mask voxels, rows in numpy C order of a[i, j, k]."""
    return np.stack([c[mask] for c in channels], axis=1)


def order_mapping(first_channel_means):
    """cluster -> label 1..K by ascending first-channel mean (voxfuse's rule)."""
    order = np.argsort(np.asarray(first_channel_means), kind="stable")
    mapping = np.empty(len(order), dtype=np.int64)
    mapping[order] = np.arange(1, len(order) + 1)
    return mapping


def hungarian_mapping(pred, truth, k):
    """cluster (0..k-1) -> label 1..k maximising summed overlap with truth."""
    from scipy.optimize import linear_sum_assignment
    conf = np.zeros((k, k), dtype=np.int64)
    np.add.at(conf, (pred, truth - 1), 1)
    rows, cols = linear_sum_assignment(conf, maximize=True)
    mapping = np.empty(k, dtype=np.int64)
    mapping[rows] = cols + 1
    return mapping


def dice(pred_labels, truth, k):
    """Dice for labels 1..k (arrays of in-mask labels)."""
    out = []
    for lab in range(1, k + 1):
        p, t = pred_labels == lab, truth == lab
        s = int(p.sum()) + int(t.sum())
        out.append(1.0 if s == 0 else 2.0 * int((p & t).sum()) / s)
    return out


def score(pred_clusters, first_channel_means, truth_in_mask, k=3):
    """Dice for both mappings: {'order': {...}, 'hungarian': {...}} with per-class Dice."""
    res = {}
    for name, mapping in (("order", order_mapping(first_channel_means)),
                          ("hungarian", hungarian_mapping(pred_clusters, truth_in_mask, k))):
        d = dice(mapping[pred_clusters], truth_in_mask, k)
        names = CLASS_NAMES if k == 3 else ["class%d" % l for l in range(1, k + 1)]
        res[name] = dict(zip(names, [round(x, 4) for x in d]))
        res[name]["mapping"] = mapping.tolist()
    return res


def true_means(channels, truth, k=3):
    """(k, C) per-class means of each channel over truth labels 1..k."""
    return np.array([[c[truth == lab].mean() for c in channels] for lab in range(1, k + 1)])


def thread_info():
    """threadpoolctl's view of the BLAS/OpenMP pools, plus OMP_NUM_THREADS and CPU count."""
    info = {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"), "cpu_count": os.cpu_count()}
    try:
        from threadpoolctl import threadpool_info
        info["threadpools"] = [{k: d.get(k) for k in ("user_api", "internal_api", "prefix",
                                                      "num_threads", "version")}
                               for d in threadpool_info()]
    except ImportError:
        info["threadpools"] = "threadpoolctl not available"
    return info


def synthetic_study(n=192, channels=3, seed=0):
    """Timing-only study: n^3 voxels (192^3 = 7,077,888), `channels` channels, 4 classes
    (background box + 3 overlapping spherical blobs), class means differing per channel,
    Gaussian noise sd 20. Returns the (n^3, channels) float64 feature matrix."""
    rng = np.random.default_rng(seed)
    g = (np.arange(n, dtype=np.float64) + 0.5) / n
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    lab = np.zeros((n, n, n), dtype=np.int8)
    for l, (cx, cy, cz, r) in enumerate([(0.5, 0.5, 0.5, 0.40), (0.40, 0.45, 0.5, 0.25),
                                         (0.62, 0.55, 0.5, 0.18)], start=1):
        lab[(x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2 < r * r] = l
    del x, y, z
    means = np.array([[100, 300, 500], [300, 800, 200], [500, 400, 700],
                      [700, 600, 350]], dtype=np.float64)[:, :channels]
    flat = lab.ravel()
    return means[flat] + 20.0 * rng.standard_normal((flat.size, channels))


# ---------------------------------------------------------------------------------------
# Shared driver for the peer scripts (sklearn_gmm.py, kmeans.py).

FULL_GRID = [(n, b) for n in (0, 5, 10) for b in (0, 30)]   # (noise_pct, bias_pct)
CHANNEL_SETS = {"T1": ["spgr"], "T1+PD+T2": ["spgr", "erly", "late"]}


def versions():
    """Versions of the Python stack in use."""
    import platform
    import scipy
    import sklearn
    import nibabel
    return {"python": platform.python_version(), "executable": sys.executable,
            "numpy": np.__version__, "scipy": scipy.__version__,
            "sklearn": sklearn.__version__, "nibabel": nibabel.__version__}


def run_suite(fit, quick, seed, synthetic, float32=False, log=sys.stderr, sets=None):
    """Run `fit` on every SRI24 configuration; returns the JSON-ready dict.

    fit(X, init_means) -> dict with keys: labels (N,), first_means (K,), n_iter, converged,
    fit_time_s, iter_time_s (measured seconds per iteration); init_means is the (3, C) truth
    class means of the degraded data (used only when the script asks for it).
    synthetic() -> dict (timing-only run), or None to skip. float32: round the degraded
    channels to float32 first, to see exactly the voxels `common.py degrade` writes.
    sets: names of CHANNEL_SETS to fit (None: every set)."""
    t_start = time.perf_counter()
    grid = [(0, 0)] if quick else FULL_GRID
    chans, truth, mask = load_sri24()
    truth_m = truth[mask]
    runs = []
    for noise, bias in grid:
        deg = degrade(chans, mask, noise, bias, seed)
        if float32:
            deg = [d.astype(np.float32).astype(np.float64) for d in deg]
        for set_name, names in CHANNEL_SETS.items():
            if sets is not None and set_name not in sets:
                continue
            idx = [SRI24_CHANNELS.index(n) for n in names]
            sel = [deg[i] for i in idx]
            X = features(sel, mask)
            r = fit(X, true_means(sel, truth))
            n_vox = X.shape[0]
            run = {"channels": set_name, "files": names, "noise_pct": noise, "bias_pct": bias,
                   "seed": seed, "voxels": n_vox,
                   "dice": score(r["labels"], r["first_means"], truth_m),
                   "n_iter": int(r["n_iter"]), "converged": bool(r["converged"]),
                   "fit_time_s": round(r["fit_time_s"], 3),
                   "fit_time_per_iter_s": round(r["fit_time_s"] / max(1, r["n_iter"]), 4),
                   "iter_time_s": round(r["iter_time_s"], 4),
                   "mvoxel_per_s_per_iter": round(n_vox / 1e6 / r["iter_time_s"], 3)}
            runs.append(run)
            d = run["dice"]["order"]
            print("%-9s noise %2g%% bias %2g%%: Dice %.3f/%.3f/%.3f  iters %d  fit %.1fs  "
                  "iter %.3fs" % (set_name, noise, bias, d["CSF"], d["GM"], d["WM"],
                                  run["n_iter"], run["fit_time_s"], run["iter_time_s"]),
                  file=log, flush=True)
    out = {"study": "sri24", "study_dir": os.path.abspath(SRI24), "mask": "tissues > 0",
           "float32": bool(float32), "configs": runs}
    if synthetic is not None and not quick:
        out["synthetic"] = synthetic()
        print("synthetic: %s" % out["synthetic"], file=log, flush=True)
    out["script_runtime_s"] = round(time.perf_counter() - t_start, 2)
    return out


def save_nifti(array, like_path, out_path):
    """Write `array` as float32 NIfTI with the header (affine, sform/qform) of like_path."""
    import nibabel as nib
    ref = nib.load(like_path)
    hdr = ref.header.copy()
    hdr.set_data_dtype(np.float32)
    img = nib.Nifti1Image(np.asarray(array, dtype=np.float32), ref.affine, hdr)
    img.header.set_slope_inter(1.0, 0.0)
    nib.save(img, out_path)


def _main(argv):
    """CLI: common.py degrade --noise PCT --bias PCT --seed S --out DIR
    writes DIR/{spgr,erly,late}.nii.gz (float32, SRI24 header) of the degraded SRI24."""
    import argparse
    ap = argparse.ArgumentParser(description=_main.__doc__)
    ap.add_argument("cmd", choices=["degrade"])
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--bias", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    chans, truth, mask = load_sri24()
    deg = degrade(chans, mask, a.noise, a.bias, a.seed)
    os.makedirs(a.out, exist_ok=True)
    for name, y in zip(SRI24_CHANNELS, deg):
        save_nifti(y, os.path.join(SRI24, name + ".nii.gz"),
                   os.path.join(a.out, name + ".nii.gz"))
    print(a.out)


if __name__ == "__main__":
    _main(sys.argv[1:])
