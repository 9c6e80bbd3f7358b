"""Volumes for the library from NumPy arrays, nibabel images or file names.

Arrays are indexed [x, y, z] like nibabel's (x fastest in memory is Fortran order). An array
in Fortran order of a supported dtype is handed to the library as it is (its bytes copied
once into the library's volume, no conversion); a C-ordered one is transposed into Fortran
order first. Everything else is refused with a voxfuse.Error naming the argument.
"""

import os

import numpy as np

from . import _voxfuse

SUPPORTED = (np.uint8, np.int16, np.uint16, np.int32, np.float32)
_NAMES = "uint8, int16, uint16, int32 or float32"


def _is_image(x):
    """A nibabel spatial image (anything with dataobj, affine and header)."""
    return all(hasattr(x, a) for a in ("dataobj", "affine", "header"))


def _codes(header):
    try:
        return int(header["sform_code"]), int(header["qform_code"])
    except (KeyError, TypeError, ValueError):
        return 1, 0


def _squeeze(a, what):
    # Trailing axes of length 1 (a 4-D NIfTI with one volume) are dropped.
    while a.ndim > 3 and a.shape[-1] == 1:
        a = a[..., 0]
    if a.ndim != 3:
        raise _voxfuse.Error(
            f"{what}: a {a.ndim}-D array of shape {tuple(a.shape)}; "
            "a volume is a 3-D array indexed [x, y, z]")
    return a


def _checked(a, what, nonfinite):
    a = np.asanyarray(a)
    if isinstance(a, np.ma.MaskedArray) or type(a) is not np.ndarray:
        a = np.asarray(a)
    a = _squeeze(a, what)
    if a.dtype == np.bool_:
        a = a.view(np.uint8)
    if a.dtype.byteorder not in ("=", "|") and a.dtype.newbyteorder("=") in SUPPORTED:
        a = a.astype(a.dtype.newbyteorder("="))  # a big-endian NIfTI's voxels
    if a.dtype not in SUPPORTED:
        hint = ""
        if a.dtype.kind == "f":
            hint = " (convert with a.astype(np.float32), or pass the nibabel image itself)"
        raise _voxfuse.Error(f"{what}: unsupported dtype {a.dtype} ({_NAMES}){hint}")
    if not (a.flags.f_contiguous or a.flags.c_contiguous):
        raise _voxfuse.Error(
            f"{what}: the array is not contiguous (a strided view); pass a copy "
            "(np.asfortranarray(a))")
    if min(a.shape) < 1:
        raise _voxfuse.Error(f"{what}: an empty array of shape {tuple(a.shape)}")
    if a.dtype.kind == "f" and nonfinite == "error":
        bad = int(a.size - np.count_nonzero(np.isfinite(a)))
        if bad:
            raise _voxfuse.Error(
                f"{what}: {bad} non-finite voxel value(s) (NaN or inf); pass "
                "nonfinite='exclude' to leave them out of the mask")
    return np.asfortranarray(a)  # no copy when already in Fortran order


def _grid(affine, spacing, what):
    affine = np.asarray(affine, dtype=np.float64)
    if affine.shape != (4, 4):
        raise _voxfuse.Error(f"{what}: the affine is {affine.shape}, not 4 x 4")
    if spacing is None:
        spacing = np.sqrt((affine[:3, :3] ** 2).sum(axis=0))
    spacing = [float(s) for s in spacing]
    if len(spacing) != 3:
        raise _voxfuse.Error(f"{what}: spacing needs 3 values")
    return affine, spacing


def to_volume(x, what, affine=None, spacing=None, nonfinite="error"):
    """A library volume of x: a file name, a nibabel image or an array.

    Returns (volume, affine) where affine is the volume's 4 x 4 voxel-to-world matrix.
    """
    if isinstance(x, (str, os.PathLike)):
        v = _voxfuse.read_volume(os.fspath(x))
        if nonfinite == "error" and v.non_finite:
            raise _voxfuse.Error(
                f"{os.fspath(x)}: {v.non_finite} non-finite voxel value(s) (NaN or inf); "
                "pass nonfinite='exclude' to leave them out of the mask")
        return v, np.array(v.affine).reshape(4, 4)
    slope, inter, codes = 1.0, 0.0, (1, 1)
    if _is_image(x):
        proxy = x.dataobj
        if hasattr(proxy, "get_unscaled"):
            data = proxy.get_unscaled()
            slope = float(getattr(proxy, "slope", 1.0))
            inter = float(getattr(proxy, "inter", 0.0))
            if not np.isfinite(slope) or slope == 0:
                slope, inter = 1.0, 0.0
        else:
            data = np.asanyarray(proxy)
        if affine is None:
            affine = x.affine
        if spacing is None:
            spacing = x.header.get_zooms()[:3]
        codes = _codes(x.header)
    else:
        data = x
        if affine is None:
            affine = np.diag([*(spacing if spacing is not None else (1.0, 1.0, 1.0)), 1.0])
    a = _checked(data, what, nonfinite)
    affine, spacing = _grid(affine, spacing, what)
    v = _voxfuse.make_volume(a, affine.reshape(-1).tolist(), spacing, codes[0], codes[1],
                             slope, inter, what)
    return v, affine


def channel_list(channels):
    """channels as a list: one volume, a list of them, or a 4-D array (last axis channels)."""
    if isinstance(channels, (list, tuple)):
        if not channels:
            raise _voxfuse.Error("channels: none given")
        return list(channels)
    if isinstance(channels, np.ndarray) and channels.ndim == 4 and channels.shape[3] > 1:
        return [np.asfortranarray(channels[..., c]) for c in range(channels.shape[3])]
    return [channels]


def name_of(x, index):
    """A channel's name: its file's stem, else "channel_<index>"."""
    path = None
    if isinstance(x, (str, os.PathLike)):
        path = os.fspath(x)
    elif _is_image(x) and getattr(x, "get_filename", None) and x.get_filename():
        path = x.get_filename()
    if path:
        base = os.path.basename(path)
        return base.split(".nii")[0] if ".nii" in base else os.path.splitext(base)[0]
    return f"channel_{index}"
