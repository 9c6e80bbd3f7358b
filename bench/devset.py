#!/usr/bin/python3
"""The classification development set, end to end through `voxfuse classify`, as a user runs it.

Cases (../shared/data, or $VOXFUSE_DATA):
  sri24            SRI24 T1+PD+T2 (and T1 alone), clean and degraded by bench/peers/common.py's
                   formulas (noise % of the in-mask 99th percentile, smooth bias field) at
                   several levels and seeds; Dice per tissue against tissues.nii.gz, classes
                   ordered by their T1 mean (CSF < GM < WM).
  ms               open_ms_patient26, T1+T2+FLAIR+T1POST: Dice of the lesion class (the class
                   voxfuse names so, else the brightest-FLAIR class) against the expert mask.
  brats2013        two BRATS 2013 patients, FLAIR+T1c within brainmask > 0.5: Dice of the
                   tumour class (named, else brightest FLAIR) against the whole tumour.
  phantom          the kidney phantom: Dice per tissue against its labels.

Usage: /usr/bin/python3 bench/devset.py [--voxfuse build/bin/voxfuse] [--work DIR]
           [--only sri24,ms,brats2013,phantom] [--classes K] [--quick] [--record NAME]
           [--cold] [-- extra classify args]
Each command runs twice and the second run is timed (--cold: the first, kernel builds
included).
--record NAME adds the rows as run NAME to bench/results/devset.json, which
bench/charts/devset.py draws (docs/charts/devset.png) beside the peers' runs.
Prints one JSON object (progress on stderr). Degraded volumes are cached under --work.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "peers"))
import common  # noqa: E402  (bench/peers/common.py: loading, degradation, Dice)

DATA = common.DATA


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# Time warm runs (--cold: each command's first run, kernel builds included).
WARM = True


def classify(voxfuse, inputs, mask, out, classes, extra):
    cmd = [voxfuse, "-q", "classify", *inputs, "-o", out]
    if mask:
        cmd += ["--mask", mask]
    if classes is not None:
        cmd += ["--classes", str(classes)]
    cmd += extra
    if WARM:  # an untimed run first: the kernel variants it needs are then built and cached
        subprocess.run(cmd, capture_output=True, text=True)
    t0 = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.time() - t0
    if r.returncode != 0:
        raise RuntimeError("voxfuse classify failed: %s\n%s" % (" ".join(cmd), r.stderr))
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    import nibabel as nib
    labels = np.asarray(nib.load(os.path.join(out, "labels.nii.gz")).dataobj).astype(np.int64)
    while labels.ndim > 3:
        labels = labels[..., 0]
    return labels, report, wall


def dice(a, b):
    s = a.sum() + b.sum()
    return 1.0 if s == 0 else 2.0 * np.logical_and(a, b).sum() / s


def lesion_class(report, flair_channel):
    """The class voxfuse names a lesion / outlier / tumour, else the brightest-FLAIR class."""
    names = report.get("class_names") or []
    for k, n in enumerate(names):
        if any(w in n for w in ("lesion", "outlier", "atypical", "tumour")):
            return k + 1, "named " + n
    means = [m["mean"][flair_channel] for m in report["model"]]
    return int(np.argmax(means)) + 1, "brightest FLAIR"


def sri24_cases(quick):
    levels = [(0, 0), (3, 20), (9, 30)] if quick else [(0, 0), (3, 20), (5, 0), (5, 30), (9, 30),
                                                      (10, 0), (12, 30)]
    seeds = [1] if quick else [1, 2]
    out = []
    for noise, bias in levels:
        for seed in seeds if (noise or bias) else [1]:
            for chans in (["spgr"], ["spgr", "erly", "late"]):
                out.append((noise, bias, seed, chans))
    return out


def run_sri24(args, extra):
    truth_path = os.path.join(DATA, "sri24", "tissues.nii.gz")
    paths = [os.path.join(DATA, "sri24", c + ".nii.gz") for c in common.SRI24_CHANNELS]
    channels, truth, mask = common.load_study(paths, truth_path)
    rows = []
    for noise, bias, seed, chans in sri24_cases(args.quick):
        tag = "n%g_b%g_s%d" % (noise, bias, seed)
        folder = os.path.join(args.work, "sri24_" + tag)
        inputs = []
        if noise == 0 and bias == 0:
            inputs = [os.path.join(DATA, "sri24", c + ".nii.gz") for c in chans]
        else:
            if not os.path.exists(os.path.join(folder, "late.nii.gz")):
                log("devset: degrading SRI24", tag)
                subprocess.run([sys.executable, os.path.join(HERE, "peers", "common.py"), "degrade",
                                "--noise", str(noise), "--bias", str(bias), "--seed", str(seed),
                                "--out", folder], check=True, capture_output=True)
            inputs = [os.path.join(folder, c + ".nii.gz") for c in chans]
        out = os.path.join(args.work, "out", "sri24_%s_%d" % (tag, len(chans)))
        labels, report, wall = classify(args.voxfuse, inputs, truth_path, out, args.classes or 3,
                                        extra)
        # Classes ordered by T1 mean (voxfuse orders by the first channel already): 1 CSF ..
        d = [dice(labels[mask] == k, truth[mask] == k) for k in (1, 2, 3)]
        row = {"case": "sri24", "noise_pct": noise, "bias_pct": bias, "seed": seed,
               "channels": "+".join({"spgr": "T1", "erly": "PD", "late": "T2"}[c] for c in chans),
               "classes": report["classes"], "dice": [round(x, 4) for x in d],
               "mean_dice": round(float(np.mean(d)), 4), "seconds": round(wall, 2)}
        log("devset:", json.dumps(row))
        rows.append(row)
    return rows


def run_lesions(args, extra, case, inputs, mask_path, truth_fn, flair_channel):
    out = os.path.join(args.work, "out", case)
    rows = []
    for k in ([args.classes] if args.classes else [4, 5, "auto"]):
        labels, report, wall = classify(args.voxfuse, inputs, mask_path, out + "_k%s" % k, k, extra)
        truth = truth_fn()
        inside = labels > 0
        cls, how = lesion_class(report, flair_channel)
        pred = labels == cls
        tp = np.logical_and(pred, truth).sum()
        row = {"case": case, "classes_asked": k, "classes": report["classes"], "class": cls,
               "chosen_by": how, "dice": round(dice(pred[inside | truth], truth[inside | truth]), 4),
               "recall": round(float(tp / max(truth.sum(), 1)), 4),
               "precision": round(float(tp / max(pred.sum(), 1)), 4), "seconds": round(wall, 2)}
        log("devset:", json.dumps(row))
        rows.append(row)
    return rows


def load_int(path):
    return common.load_volume(path)


def run_ms(args, extra):
    d = os.path.join(DATA, "open_ms_patient26")
    name = "_N4_noneck_reduced_winsor_regtoFLAIR_brain_N4_regtoMNI.nii.gz"
    inputs = [os.path.join(d, c + name) for c in ("T1", "T2", "FLAIR", "T1POST")]
    gold = os.path.join(d, "GOLD_STANDARD_N4_noneck_reduced_winsor_regtoFLAIR_regtoMNI.nii.gz")
    return run_lesions(args, extra, "ms_patient26", inputs, None, lambda: load_int(gold) > 0.5, 2)


def run_brats(args, extra):
    rows = []
    base = os.path.join(DATA, "brats2013_train")
    for p in sorted(os.listdir(base)):
        d = os.path.join(base, p)
        inputs = [os.path.join(d, "Flair_subtrMeanDivStd.nii.gz"),
                  os.path.join(d, "T1c_subtrMeanDivStd.nii.gz")]
        # The brain mask is stored as int32 scaled by 2^-32: inside where > 0.5.
        mask = os.path.join(args.work, "brats_" + p + "_mask.nii.gz")
        if not os.path.exists(mask):
            import nibabel as nib
            img = nib.load(os.path.join(d, "brainmask.nii.gz"))
            m = (np.asarray(img.get_fdata()) > 0.5).astype(np.uint8)
            nib.save(nib.Nifti1Image(m, img.affine, img.header), mask)
        truth = os.path.join(d, "OTMultiClass.nii.gz")
        rows += run_lesions(args, extra, "brats2013_" + p, inputs, mask,
                            lambda t=truth: load_int(t) > 0.5, 0)
    return rows


def run_phantom(args, extra):
    ph = os.path.join(args.work, "phantom")
    if not os.path.exists(os.path.join(ph, "labels.nii.gz")):
        subprocess.run([args.voxfuse, "-q", "phantom", "-o", ph], check=True)
    inputs = [os.path.join(ph, c + ".nii.gz") for c in ("unenhanced", "nephrographic", "excretory")]
    labels, report, wall = classify(args.voxfuse, inputs, os.path.join(ph, "mask.nii.gz"),
                                    os.path.join(args.work, "out", "phantom"), args.classes or 4,
                                    extra)
    truth = np.rint(load_int(os.path.join(ph, "labels.nii.gz"))).astype(np.int64)
    inside = truth > 0
    # Tissue t (1 fat .. 4 collecting) against the class with the largest overlap.
    d = []
    for t in range(1, 5):
        best = max(range(1, report["classes"] + 1),
                   key=lambda k: np.logical_and(labels[inside] == k, truth[inside] == t).sum())
        d.append(round(dice(labels[inside] == best, truth[inside] == t), 4))
    row = {"case": "phantom", "classes": report["classes"], "dice": d,
           "mean_dice": round(float(np.mean(d)), 4), "seconds": round(wall, 2)}
    log("devset:", json.dumps(row))
    return [row]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--voxfuse", default=os.path.join(HERE, "..", "build", "bin", "voxfuse"))
    ap.add_argument("--work", default=os.path.join(HERE, "..", "build", "devset"))
    ap.add_argument("--only", default="sri24,ms,brats2013,phantom")
    ap.add_argument("--classes", default=None)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--record", metavar="NAME",
                    help="also add the rows as run NAME to bench/results/devset.json")
    ap.add_argument("--cold", action="store_true",
                    help="time each command's first run (by default an untimed run precedes it, "
                         "so kernel builds are not counted)")
    ap.add_argument("extra", nargs="*", help="extra classify arguments (after --)")
    args = ap.parse_args()
    global WARM
    WARM = not args.cold
    os.makedirs(os.path.join(args.work, "out"), exist_ok=True)
    runs = {"sri24": run_sri24, "ms": run_ms, "brats2013": run_brats, "phantom": run_phantom}
    rows = []
    t0 = time.time()
    for name in args.only.split(","):
        rows += runs[name](args, args.extra)
    if args.record:
        common.record_run(os.path.join(HERE, "results", "devset.json"), args.record, rows)
    print(json.dumps({"devset": rows, "extra_args": args.extra, "seconds": round(time.time() - t0, 1)},
                     indent=1))


if __name__ == "__main__":
    main()
