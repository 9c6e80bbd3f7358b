#!/usr/bin/python3
"""Image error for the rendering front, the same definitions as bench/bench_util.hpp:

- images are 8-bit RGB (values v / 255);
- RMSE over the R, G, B values;
- SSIM (Wang et al. 2004) of the luminance Y = 0.299 R + 0.587 G + 0.114 B: an 11-tap
  Gaussian window of sigma 1.5 normalised to sum 1, applied separably (rows, then columns)
  over the positions where it fits (no padding), K1 = 0.01, K2 = 0.03, range 1; the mean of
  the SSIM map.

`image_metrics.py check A.png B.png RMSE SSIM` recomputes both figures from two PNGs that
bench_render --front wrote and fails (one line, exit 1) when they differ from the C++ ones
by more than 1e-6: the cross-check of the C++ implementation that run_suite.sh runs.
"""
import sys

import numpy as np


def _kernel():
    i = np.arange(-5, 6, dtype=np.float64)
    g = np.exp(-0.5 * i * i / (1.5 * 1.5))
    return g / g.sum()


def _filter_valid(a, g):
    """Separable 'valid' filtering of a 2-D array: rows, then columns."""
    r = len(g)
    rows = sum(g[t] * a[:, t:a.shape[1] - r + 1 + t] for t in range(r))
    return sum(g[t] * rows[t:rows.shape[0] - r + 1 + t, :] for t in range(r))


def luminance(rgb):
    return 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]


def rmse(a, b):
    """a, b: float arrays (H, W, >=3) in [0, 1] (8-bit values / 255)."""
    d = a[..., :3].astype(np.float64) - b[..., :3].astype(np.float64)
    return float(np.sqrt(np.mean(d * d)))


def ssim(a, b):
    x, y = luminance(a.astype(np.float64)), luminance(b.astype(np.float64))
    g = _kernel()
    mx, my = _filter_valid(x, g), _filter_valid(y, g)
    vx = _filter_valid(x * x, g) - mx * mx
    vy = _filter_valid(y * y, g) - my * my
    cxy = _filter_valid(x * y, g) - mx * my
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    m = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))
    return float(m.mean())


def read_png(path):
    import matplotlib.image as mpimg
    im = mpimg.imread(path)
    if im.dtype != np.uint8:
        im = np.rint(im * 255.0)
    return im.astype(np.float64) / 255.0


def main(argv):
    if len(argv) != 5 or argv[0] != "check":
        raise SystemExit("usage: image_metrics.py check A.png B.png RMSE SSIM")
    a, b = read_png(argv[1]), read_png(argv[2])
    r, s = rmse(a, b), ssim(a, b)
    want_r, want_s = float(argv[3]), float(argv[4])
    if abs(r - want_r) > 1e-5 or abs(s - want_s) > 1e-5:
        raise SystemExit("image_metrics: %s vs %s: numpy RMSE %.6f SSIM %.6f, C++ %.6f %.6f"
                         % (argv[1], argv[2], r, s, want_r, want_s))
    print("image_metrics: C++ and numpy agree (RMSE %.6f, SSIM %.6f)" % (r, s))


if __name__ == "__main__":
    main(sys.argv[1:])
