#!/usr/bin/python3
"""Draws docs/own_grids.png: one MR exam's sagittal 3D T1 and oblique field map, each on its
own grid, rendered in one frame by `voxfuse render` (rays on the T1's grid, the field map
sampled through its own transform). Columns: the T1, the field map, the T1 with the field
map's outline in green; rows: from behind (azimuth 0) and from the side (azimuth 90).

Usage: /usr/bin/python3 scripts/own_grids_picture.py [--voxfuse build/bin/voxfuse]
       [--exam ../shared/data/dicom/dcm_qa_xa30/In] [-o docs/own_grids.png]
Needs Pillow and numpy (Debian's python3-pil, python3-numpy)."""
import argparse
import os
import subprocess
import tempfile

import numpy as np
from PIL import Image

here = os.path.dirname(os.path.abspath(__file__))
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--voxfuse", default=os.path.join(here, "..", "build", "bin", "voxfuse"))
ap.add_argument("--exam", default=os.path.join(here, "..", "..", "shared", "data", "dicom",
                                               "dcm_qa_xa30", "In"))
ap.add_argument("-o", "--out", default=os.path.join(here, "..", "docs", "own_grids.png"))
args = ap.parse_args()


def render(index, azimuth, path):
    subprocess.run([args.voxfuse, "-q", "render", args.exam + "#5", args.exam + "#8.1", "--grid",
                    "1", "--mode", "PF-OPP", "--decision", "fixed", "--index", str(index),
                    "--fit", "grid", "--ortho", "--size", "320", "320", "--elevation", "0",
                    "--azimuth", str(azimuth), "-o", path], check=True)
    return np.asarray(Image.open(path).convert("RGB"))


def outline(img):
    """The edge of img's silhouette (pixels brighter than the background) as a mask."""
    m = img.max(axis=2) > 24
    inner = m.copy()
    inner[1:, :] &= m[:-1, :]
    inner[:-1, :] &= m[1:, :]
    inner[:, 1:] &= m[:, :-1]
    inner[:, :-1] &= m[:, 1:]
    return m & ~inner


rows = []
with tempfile.TemporaryDirectory() as tmp:
    for azimuth in (0, 90):
        t1 = render(0, azimuth, os.path.join(tmp, "t1.png"))
        fmap = render(1, azimuth, os.path.join(tmp, "fmap.png"))
        both = t1.copy()
        both[outline(fmap)] = (60, 230, 60)
        rows.append(np.concatenate([t1, fmap, both], axis=1))
Image.fromarray(np.concatenate(rows, axis=0)).save(args.out)
print("wrote", args.out)
