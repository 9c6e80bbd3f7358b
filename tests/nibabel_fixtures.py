#!/usr/bin/python3
"""Writes NIfTI and ANALYZE files with nibabel in every layout voxfuse reads, and what nibabel
reads back from each, for tests/test_io_nibabel.cpp.

Usage: nibabel_fixtures.py OUT_DIR  ->  OUT_DIR/*.nii ... and OUT_DIR/manifest.json

Each manifest entry: the file, its dims, nibabel's values (get_fdata(), x fastest), the
affine voxfuse must find (nibabel's sform when sform_code > 0, else its qform when qform_code
> 0, else the pixdim diagonal; for ANALYZE nibabel's own affine, SPM's origin rule), the
xform codes, or the error voxfuse must give ("error": a piece of the message).
"""
import json
import os
import sys

import nibabel as nib
import numpy as np

OUT = sys.argv[1]
os.makedirs(OUT, exist_ok=True)
rng = np.random.default_rng(20261217)
SHAPE = (5, 4, 3)
entries = []


def oblique(shear=0.0):
    """Rotation about z and x, voxel sizes 1.5 x 2 x 2.5, a translation; optional shear."""
    a, b = np.deg2rad(30), np.deg2rad(-12)
    rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    m = rz @ rx @ np.diag([1.5, 2.0, 2.5])
    m[0, 1] += shear
    aff = np.eye(4)
    aff[:3, :3] = m
    aff[:3, 3] = [-90.0, 126.5, -72.25]
    return aff


def values(dtype):
    info = np.iinfo(dtype) if np.issubdtype(dtype, np.integer) else None
    if info is None:
        v = rng.normal(0, 1000, SHAPE)
    else:
        lo = max(info.min, -2**31)
        hi = min(info.max, 2**31 - 1)
        v = rng.integers(lo, hi, SHAPE, endpoint=True, dtype=np.int64)
        v.flat[0], v.flat[1] = lo, hi  # both ends of the type (within i32 for the wide ones)
    return v.astype(dtype)


def expected_affine(img):
    hdr = img.header
    if isinstance(hdr, nib.Nifti1Header):  # NIfTI-1 and -2
        if int(hdr["sform_code"]) > 0:
            return hdr.get_sform()
        if int(hdr["qform_code"]) > 0:
            return hdr.get_qform()
        return np.diag(list(hdr.get_zooms()[:3]) + [1.0])
    return img.affine


def record(name, img, **extra):
    path = os.path.join(OUT, name)
    nib.save(img, path)
    back = nib.load(path)
    hdr = back.header
    entry = {"file": name, "dims": list(back.shape[:3]), "dtype": str(back.get_data_dtype())}
    if "error" in extra:
        entry.update(extra)
    else:
        data = np.asarray(back.get_fdata(), dtype=np.float64)
        entry["values"] = [None if not np.isfinite(x) else float(x)
                           for x in data.reshape(-1, order="F")]
        entry["nonfinite"] = [str(x) for x in data.reshape(-1, order="F") if not np.isfinite(x)]
        entry["affine"] = [float(x) for x in expected_affine(back).reshape(-1)]
        if isinstance(hdr, nib.Nifti1Header):
            entry["sform_code"] = int(hdr["sform_code"])
            entry["qform_code"] = int(hdr["qform_code"])
        entry.update(extra)
    entries.append(entry)


def nifti(cls, data, aff, endian="<", sform=1, qform=1, qaff=None, slope=None, inter=None):
    hdr = (nib.Nifti2Header if cls in (nib.Nifti2Image, nib.Nifti2Pair) else nib.Nifti1Header)(
        endianness=endian)
    hdr.set_data_dtype(data.dtype)  # else a new header's float32
    img = cls(data, None, header=hdr)
    img.set_sform(aff, code=sform)
    img.set_qform(None if qaff is False else qaff if qaff is not None else aff, code=qform)
    if slope is not None:
        img.header.set_slope_inter(slope, inter)
    return img


# Every data type, both byte orders, NIfTI-1 single files (plain and gzip).
for dt in [np.uint8, np.int8, np.int16, np.uint16, np.int32, np.uint32, np.int64, np.uint64,
           np.float32, np.float64]:
    for endian in "<>":
        tag = f"{np.dtype(dt).name}_{'le' if endian == '<' else 'be'}"
        ext = ".nii.gz" if endian == "<" else ".nii"
        record(f"n1_{tag}{ext}", nifti(nib.Nifti1Image, values(dt), oblique(), endian))
        # NIfTI-2 single files, and NIfTI-1 .hdr/.img pairs, for a few types.
        if dt in (np.int16, np.float32, np.uint8, np.float64):
            record(f"n2_{tag}.nii", nifti(nib.Nifti2Image, values(dt), oblique(), endian))
            record(f"pair_{tag}.hdr", nifti(nib.Nifti1Pair, values(dt), oblique(), endian))
record("pair_gz_int16.hdr.gz", nifti(nib.Nifti1Pair, values(np.int16), oblique()))

# Every combination of xform codes (0 unknown, 1 scanner, 2 aligned, 3 Talairach, 4 MNI),
# with a qform that differs from the sform, so which one was taken shows.
qaff = oblique()
qaff[:3, 3] += [7.0, -3.0, 11.0]
for s in range(5):
    for q in range(5):
        record(f"codes_s{s}_q{q}.nii", nifti(nib.Nifti1Image, values(np.int16), oblique(0.3), "<",
                                              sform=s, qform=q, qaff=qaff))

# Scaling, and NaN / inf kept as they are.
record("scaled_int16.nii", nifti(nib.Nifti1Image, values(np.int16), oblique(), slope=0.25,
                                 inter=-100.0))
f = values(np.float32)
f.flat[3], f.flat[4], f.flat[5] = np.nan, np.inf, -np.inf
record("nonfinite_float32.nii.gz", nifti(nib.Nifti1Image, f, oblique()))
d = values(np.float64)
d.flat[2] = np.nan
record("nonfinite_float64_be.nii", nifti(nib.Nifti1Image, d, oblique(), ">"))

# ANALYZE 7.5 pairs: without an origin (nibabel puts voxel 0 so the centre is at 0), and
# SPM's originator field.
record("analyze_int16.hdr", nib.AnalyzeImage(values(np.int16), np.diag([2.0, 3.0, 4.0, 1.0])))
spm = nib.Spm99AnalyzeImage(values(np.int16), None)
spm.header.set_zooms((2.0, 3.0, 4.0))
spm.header["origin"][:3] = [3, 2, 2]
record("analyze_spm_origin.hdr", spm)

# What voxfuse refuses: values that do not fit, a singular sform, no voxel size.
big = values(np.float64)
big.flat[0] = 1e300
record("float64_beyond_float32.nii", nifti(nib.Nifti1Image, big, oblique()),
       error="beyond the float32 range")
wide = values(np.int64)
wide.flat[0] = 2**40
record("int64_beyond_int32.nii", nifti(nib.Nifti1Image, wide, oblique()), error="do not fit in i32")
flat = oblique()
flat[:3, 2] = 0
record("singular_sform.nii", nifti(nib.Nifti1Image, values(np.int16), flat, qform=0, qaff=False),
       error="is singular")
huge = nifti(nib.Nifti1Image, values(np.int16), oblique(), slope=1e38, inter=0.0)
record("scaled_beyond_float32.nii", huge, error="beyond the float32 range")

with open(os.path.join(OUT, "manifest.json"), "w") as out:
    json.dump({"nibabel": nib.__version__, "numpy": np.__version__, "files": entries}, out)
