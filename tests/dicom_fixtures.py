#!/usr/bin/python3
"""Reads the shared DICOM data with pydicom (an independent reader) and writes tiny bad
series made from it, for tests/test_dicom.cpp.

Usage: dicom_fixtures.py DICOM_DATA_DIR OUT_DIR [PARTS]  ->  OUT_DIR/manifest.json, ...
PARTS: comma-separated among series, bad, rescaled, dcm2niix, compressed (default: all).

Each "series" entry: the data folder scanned, SeriesInstanceUID, echo time (-1 if none), image
type, dims (columns, rows, slices), the 4x4 voxel-to-RAS affine and a float32 file of the
scaled values (x fastest). Grouping, sorting and geometry follow DICOM PS3.3 C.7.6.2.1.1:
voxel (i, j) lies at IPP + i * row_cosine * PixelSpacing[1] + j * col_cosine * PixelSpacing[0];
slices are sorted by IPP . (row x col); LPS becomes RAS by negating x and y. Each "bad" entry:
a folder or file and a piece of the error voxfuse must give.

With dcm2niix on PATH (Debian's dcm2niix), "dcm2niix" lists its NIfTI conversion of each
data folder (file, SeriesNumber, echo time in ms) for a second, fully independent
geometry check; with gdcmconv (libgdcm-tools), "compressed" lists copies of the field map
series in the lossless compressed transfer syntaxes (file meta checked by pydicom).
"""
import copy
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pydicom

DATA, OUT = sys.argv[1], sys.argv[2]
PARTS = sys.argv[3].split(",") if len(sys.argv) > 3 else ["series", "bad", "rescaled", "dcm2niix", "compressed"]
os.makedirs(OUT, exist_ok=True)
ROOTS = ["dcm_qa_ct/In", "dcm_qa_xa30i/In", "dcm_qa_xa30/In"]


def frames_of(path):
    """(key, geometry, values) per 2D image of a file; None for what has no geometry."""
    ds = pydicom.dcmread(path)
    if "PixelData" not in ds or ds.file_meta.MediaStorageSOPClassUID == "1.2.840.10008.1.3.10":
        return []
    pixels = ds.pixel_array.astype(np.float64)
    out = []
    if "PerFrameFunctionalGroupsSequence" in ds:
        shared = ds.SharedFunctionalGroupsSequence[0] if "SharedFunctionalGroupsSequence" in ds else None

        def group(item, name):
            for src in (item, shared):
                if src is not None and name in src:
                    return src[name].value[0]
            return None

        for k, item in enumerate(ds.PerFrameFunctionalGroupsSequence):
            pos, ori = group(item, "PlanePositionSequence"), group(item, "PlaneOrientationSequence")
            mea, pvt = group(item, "PixelMeasuresSequence"), group(item, "PixelValueTransformationSequence")
            echo = group(item, "MREchoSequence")
            ftype = group(item, "MRImageFrameTypeSequence")
            slope = float(pvt.RescaleSlope) if pvt is not None else 1.0
            inter = float(pvt.RescaleIntercept) if pvt is not None else 0.0
            te = float(echo.EffectiveEchoTime) if echo is not None else -1.0
            itype = "\\".join(ftype.FrameType) if ftype is not None else "\\".join(ds.ImageType)
            out.append(((ds.SeriesInstanceUID, te, itype),
                        (ori.ImageOrientationPatient, pos.ImagePositionPatient, mea.PixelSpacing),
                        pixels[k] * slope + inter))
        return out
    if "ImageOrientationPatient" not in ds:
        return []
    slope, inter = float(ds.get("RescaleSlope", 1)), float(ds.get("RescaleIntercept", 0))
    te = float(ds.EchoTime) if "EchoTime" in ds else -1.0
    out.append(((ds.SeriesInstanceUID, te, "\\".join(ds.ImageType)),
                (ds.ImageOrientationPatient, ds.ImagePositionPatient, ds.PixelSpacing),
                pixels * slope + inter))
    return out


def volume(frames):
    iop, _, ps = frames[0][1]
    row, col = np.array(iop[:3], float), np.array(iop[3:], float)
    normal = np.cross(row, col)
    frames = sorted(frames, key=lambda f: float(np.dot(np.array(f[1][1], float), normal)))
    first, last = np.array(frames[0][1][1], float), np.array(frames[-1][1][1], float)
    if len(frames) > 1:
        step = (last - first) / (len(frames) - 1)
    else:
        step = normal  # one slice: voxfuse takes SliceThickness; the test skips this column
    aff = np.eye(4)
    aff[:3, 0], aff[:3, 1] = row * float(ps[1]), col * float(ps[0])
    aff[:3, 2], aff[:3, 3] = step, first
    aff = np.diag([-1.0, -1.0, 1.0, 1.0]) @ aff
    data = np.stack([f[2] for f in frames])  # slices, rows, columns: x fastest when flattened
    return aff, data


entries = []
for root in ROOTS if "series" in PARTS else []:
    groups = {}
    for dirpath, _, names in sorted(os.walk(os.path.join(DATA, root))):
        for n in sorted(names):
            for key, geom, vals in frames_of(os.path.join(dirpath, n)):
                groups.setdefault(key, []).append((key, geom, vals))
    for key, frames in sorted(groups.items()):
        aff, data = volume(frames)
        name = "series_%d.f32" % len(entries)
        data.astype(np.float32).tofile(os.path.join(OUT, name))
        entries.append({"root": root, "uid": key[0], "echo_time": key[1], "image_type": key[2],
                        "dims": [data.shape[2], data.shape[1], data.shape[0]],
                        "affine": aff.flatten().tolist(), "values": name})

# --- Bad series, from the 33-slice oblique field map (64x64 slices) ---
SRC = os.path.join(DATA, "dcm_qa_xa30i/In/9001_gre_field_mapping")
src = [pydicom.dcmread(os.path.join(SRC, n)) for n in sorted(os.listdir(SRC))]
normal = np.cross(np.array(src[0].ImageOrientationPatient[:3], float),
                  np.array(src[0].ImageOrientationPatient[3:], float))
src.sort(key=lambda d: float(np.dot(np.array(d.ImagePositionPatient, float), normal)))
step = float(np.dot(np.array(src[1].ImagePositionPatient, float) -
                    np.array(src[0].ImagePositionPatient, float), normal))
bad = []


def write_series(name, datasets, error):
    d = os.path.join(OUT, "bad", name)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    for k, ds in enumerate(datasets):
        ds.save_as(os.path.join(d, "IM%03d.dcm" % k))
    bad.append({"path": d, "error": error})


def moved(ds, offset):
    ds = copy.deepcopy(ds)
    ds.ImagePositionPatient = [round(float(v), 5) for v in np.array(ds.ImagePositionPatient, float) + offset]
    return ds


def make_bad():
    write_series("missing_slice", src[:16] + src[17:], "missing slice(s)")
    write_series("uneven_spacing", src[:16] + [moved(d, 0.3 * step * normal) for d in src[16:]],
                 "uneven slice spacing")
    col = np.array(src[0].ImageOrientationPatient[3:], float)
    tan = np.tan(np.deg2rad(15))
    write_series("gantry_tilt", [moved(d, k * step * tan * col) for k, d in enumerate(src)],
                 "gantry tilt")
    rot = copy.deepcopy(src[5])
    c, s = np.cos(np.deg2rad(10)), np.sin(np.deg2rad(10))
    r, cl = np.array(rot.ImageOrientationPatient[:3], float), np.array(rot.ImageOrientationPatient[3:], float)
    rot.ImageOrientationPatient = [round(float(v), 6) for v in np.concatenate([c * r + s * cl, -s * r + c * cl])]
    write_series("mixed_orientation", src[:5] + [rot] + src[6:], "mixed orientations")
    sr = copy.deepcopy(src[0])
    for kw in ["PixelData", "Rows", "Columns", "BitsAllocated", "BitsStored", "HighBit",
               "PixelRepresentation", "SamplesPerPixel", "PhotometricInterpretation"]:
        if kw in sr:
            delattr(sr, kw)
    sr.SOPClassUID = sr.file_meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.88.11"
    sr.Modality = "SR"
    write_series("non_image", [sr], "no image series")
    bad.append({"path": os.path.join(OUT, "bad", "non_image", "IM000.dcm"), "error": "not an image"})
    # Secondary captures without geometry alone: skipped with a warning, so nothing is left.
    sc_dir = os.path.join(DATA, "dcm_qa_xa30i/In/20001_asl_2d_tra")
    scs = [pydicom.dcmread(os.path.join(sc_dir, n)) for n in sorted(os.listdir(sc_dir))]
    write_series("secondary_capture_only",
                 [d for d in scs if d.SOPClassUID == "1.2.840.10008.5.1.4.1.1.7"][:3],
                 "no image series with geometry")


if "bad" in PARTS:
    make_bad()

# --- Per-slice Rescale Slope / Intercept (slice k: slope 1 + k / 8, intercept k - 16), in
# shuffled file order: voxfuse must sort and scale each slice, here into float32 ---
rescaled = []
if "rescaled" in PARTS:
    d = os.path.join(OUT, "rescaled")
    os.makedirs(d, exist_ok=True)
    planes = []
    for k, ds in enumerate(src):
        ds = copy.deepcopy(ds)
        ds.RescaleSlope, ds.RescaleIntercept = 1 + k / 8, k - 16
        ds.save_as(os.path.join(d, "IM%03d.dcm" % ((k * 7) % len(src))))
        planes.append(ds.pixel_array.astype(np.float64) * (1 + k / 8) + (k - 16))
    np.stack(planes).astype(np.float32).tofile(os.path.join(OUT, "rescaled.f32"))
    rescaled.append({"path": d, "values": "rescaled.f32"})

# --- dcm2niix's conversion of every folder: its own sorting, flips and affine ---
converted = []
if "dcm2niix" in PARTS and shutil.which("dcm2niix"):
    for k, root in enumerate(ROOTS):
        d = os.path.join(OUT, "dcm2niix", str(k))
        os.makedirs(d, exist_ok=True)
        subprocess.run(["dcm2niix", "-z", "n", "-b", "y", "-ba", "n", "-f", "%s_%j", "-o", d,
                        os.path.join(DATA, root)], check=True, stdout=subprocess.DEVNULL)
        for n in sorted(os.listdir(d)):
            if n.endswith(".json"):
                meta = json.load(open(os.path.join(d, n)))
                te = meta.get("EchoTime")
                converted.append({"root": root, "nii": os.path.join(d, n[:-5] + ".nii"),
                                  "series_number": str(meta.get("SeriesNumber", "")),
                                  "echo_time": round(te * 1000, 6) if te is not None else -1.0})

# --- Lossless compressed copies of the field map (GDCM encodes, voxfuse decodes) ---
compressed = []
if "compressed" in PARTS and shutil.which("gdcmconv"):
    for flag in ["--jpeg", "--jpegls", "--j2k", "--rle"]:
        d = os.path.join(OUT, "compressed", flag.strip("-"))
        os.makedirs(d, exist_ok=True)
        for n in sorted(os.listdir(SRC)):
            subprocess.run(["gdcmconv", flag, os.path.join(SRC, n), os.path.join(d, n)], check=True)
        ts = pydicom.dcmread(os.path.join(d, n), stop_before_pixels=True).file_meta.TransferSyntaxUID
        compressed.append({"path": d, "transfer_syntax": str(ts), "name": ts.name,
                           "compressed": bool(ts.is_compressed)})

with open(os.path.join(OUT, "manifest.json"), "w") as f:
    json.dump({"pydicom": pydicom.__version__, "series": entries, "bad": bad,
               "dcm2niix": converted, "compressed": compressed, "rescaled": rescaled}, f, indent=1)
