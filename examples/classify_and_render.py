#!/usr/bin/python3
"""Classify the SRI24 atlas (T1, PD, T2) into CSF, grey and white matter, render the result,
and save it with nibabel and matplotlib.

usage: examples/classify_and_render.py [--data DIR] [--out DIR] [--max-iter N]

DIR holds spgr.nii.gz, erly.nii.gz, late.nii.gz (and tissues.nii.gz, the atlas' own
segmentation, for Dice); default ../shared/data/sri24 beside the checkout. Writes into OUT
(default voxfuse-python-example/): labels.nii.gz and probabilities.nii.gz (nibabel, on the
atlas' affine), render.png (the classes ray cast in the composed mode), t1_render.png (T1
through its default transfer function) and overview.png (slices and renders, matplotlib).
"""
import argparse
import os
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import nibabel as nib  # noqa: E402
import numpy as np  # noqa: E402

import voxfuse  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.path.join(HERE, "..", "..", "shared", "data", "sri24"))
    ap.add_argument("--out", default="voxfuse-python-example")
    ap.add_argument("--max-iter", type=int, default=100)
    args = ap.parse_args()
    names = ("spgr", "erly", "late")
    paths = [os.path.join(args.data, f"{n}.nii.gz") for n in names]
    missing = [p for p in paths if not os.path.exists(p)]
    if missing:
        sys.exit(f"classify_and_render: {missing[0]} not found (give the SRI24 folder with --data)")
    os.makedirs(args.out, exist_ok=True)

    print("devices:", ", ".join(d["name"] + (" (chosen)" if d["chosen"] else "")
                                for d in voxfuse.devices()))
    images = [nib.load(p) for p in paths]
    t0 = time.perf_counter()
    c = voxfuse.classify(images, classes=3, max_iterations=args.max_iter,
                         progress=lambda it, ll: print(f"\r  EM iteration {it}: "
                                                       f"log-likelihood {ll:.6g}", end=""))
    print(f"\nclassified {c.masked_voxels} voxels into {c.classes} classes in "
          f"{time.perf_counter() - t0:.1f} s ({c.iterations} iterations, "
          f"{'converged' if c.converged else 'not converged'})")
    for k, (mean, w) in enumerate(zip(c.model.means, c.model.weights), 1):
        print(f"  class {k}: weight {w:.3f}, mean T1/PD/T2 " + " / ".join(f"{m:.0f}" for m in mean))

    truth_path = os.path.join(args.data, "tissues.nii.gz")
    if os.path.exists(truth_path):
        truth = np.asanyarray(nib.load(truth_path).dataobj).reshape(c.labels.shape)
        # Classes are ordered by their first channel's mean: T1 is darkest in CSF, then GM, WM.
        for k, tissue in enumerate(("CSF", "GM", "WM"), 1):
            a, b = c.labels == k, truth == k
            print(f"  Dice {tissue}: {2 * np.sum(a & b) / (np.sum(a) + np.sum(b)):.3f}")

    probs, labels = c.to_nibabel()
    nib.save(labels, os.path.join(args.out, "labels.nii.gz"))
    nib.save(probs, os.path.join(args.out, "probabilities.nii.gz"))

    scene = voxfuse.Scene(probabilities=c)
    classes = scene.render(size=(512, 512), azimuth=30, elevation=15, zoom=1.6,
                           materials=[(0.2, 0.4, 1.0, 0.05), (0.9, 0.3, 0.2, 0.02),
                                      (1.0, 1.0, 0.9, 0.15)])
    t1 = voxfuse.render(channels=images[0], size=(512, 512), azimuth=30, elevation=15, zoom=1.6)
    plt.imsave(os.path.join(args.out, "render.png"), classes.to_uint8())
    plt.imsave(os.path.join(args.out, "t1_render.png"), t1.to_uint8())

    z = c.labels.shape[2] // 2
    t1_slice = np.asanyarray(images[0].dataobj).reshape(c.labels.shape)[..., z]
    fig, ax = plt.subplots(1, 4, figsize=(16, 4.4))
    ax[0].imshow(t1_slice.T, cmap="gray", origin="lower")
    ax[0].set_title(f"T1, slice {z}")
    ax[1].imshow(c.labels[..., z].T, cmap="viridis", origin="lower", interpolation="nearest")
    ax[1].set_title("labels (1 CSF, 2 GM, 3 WM)")
    ax[2].imshow(classes.to_uint8())
    ax[2].set_title(f"classes, composed ({classes.stats['ms']:.0f} ms)")
    ax[3].imshow(t1.to_uint8())
    ax[3].set_title(f"T1, PF-OPP ({t1.stats['ms']:.0f} ms)")
    for a in ax:
        a.axis("off")
    fig.suptitle("SRI24 atlas (Rohlfing et al. 2010, CC BY-SA 3.0) classified by voxfuse")
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    fig.savefig(os.path.join(args.out, "overview.png"), dpi=80)
    print(f"wrote {args.out}/labels.nii.gz, probabilities.nii.gz, render.png, t1_render.png, "
          "overview.png")


if __name__ == "__main__":
    main()
