#!/usr/bin/python3
"""Where the three-channel SRI24 classification differs from T1 alone: Dice and the confusion
of tissues (reference rows CSF / GM / WM, labels columns) by depth in the mask (1 = the mask's
outer shell of voxels, chessboard distance), for two `voxfuse classify` output folders and
for the average of their probability maps.

Usage: /usr/bin/python3 bench/peers/edge_shell.py THREE_CHANNEL_OUT T1_OUT [--truth TISSUES]
(both folders from `voxfuse classify ... --mask tissues.nii.gz --classes 3`; --truth defaults to
../shared/data/sri24/tissues.nii.gz).
"""
import argparse
import os
import sys

import numpy as np
from scipy import ndimage

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def probabilities(folder):
    return np.stack([common.load_volume(os.path.join(folder, "prob_%d.nii.gz" % k))
                     for k in (1, 2, 3)])


def report(name, labels, truth, depth):
    inside = truth > 0
    d = common.dice(labels[inside], truth[inside], 3)
    print("%-12s Dice CSF / GM / WM %.3f / %.3f / %.3f (mean %.4f)" % (name, *d, np.mean(d)))
    for lo, hi, what in ((1, 1, "depth 1"), (2, 2, "depth 2"), (3, 3, "depth 3"),
                         (4, 10 ** 6, "depth >= 4")):
        sel = (depth >= lo) & (depth <= hi)
        rows = [[int(np.sum(sel & (truth == r) & (labels == c))) for c in (1, 2, 3)]
                for r in (1, 2, 3)]
        print("  %-10s %8d voxels, confusion %s" % (what, int(sel.sum()), rows))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("three")
    ap.add_argument("t1")
    ap.add_argument("--truth", default=os.path.join(common.DATA, "sri24", "tissues.nii.gz"))
    a = ap.parse_args()
    truth = common.load_volume(a.truth).astype(int)
    mask = truth > 0
    depth = ndimage.distance_transform_cdt(mask, metric="chessboard")
    p3, p1 = probabilities(a.three), probabilities(a.t1)
    for name, p in (("3 channels", p3), ("T1 alone", p1), ("average", p3 + p1)):
        report(name, np.where(mask, np.argmax(p, 0) + 1, 0), truth, depth)


if __name__ == "__main__":
    main()
