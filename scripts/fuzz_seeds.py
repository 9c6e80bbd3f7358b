#!/usr/bin/env python3
"""Seed corpus for fuzz_nifti_header: the headers of real NIfTI files, shrunk to small volumes.

usage: fuzz_seeds.py DATA_DIR OUT_DIR [--max N]

Every .nii / .nii.gz under DATA_DIR (read-only is fine) gives two seeds in OUT_DIR: its
NIfTI-1 header with dims cut to at most 4x4x4 (datatype, pixdim, sform/qform, scaling kept)
followed by zero voxels, and the same header converted to NIfTI-2. Only the standard library.
"""
import gzip
import os
import struct
import sys


def read_head(path, n=352):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        return f.read(n)


def n1_fields(h):
    for end in "<>":
        if struct.unpack(end + "i", h[:4])[0] == 348:
            return end
    return None


def shrink_n1(h, end):
    h = bytearray(h[:348])
    dim = list(struct.unpack(end + "8h", h[40:56]))
    for i in range(1, 4):
        dim[i] = max(1, min(dim[i], 4))
    for i in range(4, 8):
        dim[i] = 1 if i <= dim[0] else dim[i]
    h[40:56] = struct.pack(end + "8h", *dim)
    bitpix = struct.unpack(end + "h", h[72:74])[0]
    struct.pack_into(end + "f", h, 108, 352.0)  # vox_offset
    nvox = dim[1] * dim[2] * dim[3]
    return dim, bitpix, bytes(h) + b"\0" * 4 + b"\0" * (nvox * max(bitpix, 8) // 8)


def to_n2(h1, end):
    u = lambda fmt, off: struct.unpack_from(end + fmt, h1, off)
    dim = u("8h", 40)
    datatype, bitpix = u("h", 70)[0], u("h", 72)[0]
    p1, p2, p3 = u("3f", 56)
    pixdim = u("8f", 76)
    slope, inter = u("f", 112)[0], u("f", 116)[0]
    cal_max, cal_min, slice_dur, toffset = u("4f", 124)
    descrip, aux = h1[148:228], h1[228:252]
    qform, sform = u("h", 252)[0], u("h", 254)[0]
    quat = u("6f", 256)
    srow = u("12f", 280)
    intent_name = h1[328:344]
    h = struct.pack("<i8s", 540, b"n+2\0\r\n\032\n")
    h += struct.pack("<hh", datatype, bitpix)
    h += struct.pack("<8q", *dim)
    h += struct.pack("<3d", p1, p2, p3)
    h += struct.pack("<8d", *pixdim)
    h += struct.pack("<q", 544)
    h += struct.pack("<6d", slope, inter, cal_max, cal_min, slice_dur, toffset)
    h += struct.pack("<qq", 0, 0)
    h += descrip + aux
    h += struct.pack("<ii", qform, sform)
    h += struct.pack("<6d", *quat)
    h += struct.pack("<12d", *srow)
    h += struct.pack("<iii", 0, 0, 0)
    h += intent_name + b"\0" + b"\0" * 15
    assert len(h) == 540, len(h)
    nvox = dim[1] * dim[2] * dim[3]
    return h + b"\0" * 4 + b"\0" * (nvox * max(bitpix, 8) // 8)


def main():
    args = sys.argv[1:]
    limit = 64
    if "--max" in args:
        i = args.index("--max")
        limit = int(args[i + 1])
        del args[i : i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    data, out = args
    os.makedirs(out, exist_ok=True)
    paths = []
    for root, _, files in os.walk(data):
        paths += [os.path.join(root, f) for f in files if f.endswith((".nii", ".nii.gz"))]
    count = 0
    for p in sorted(paths)[:limit]:
        try:
            h = read_head(p)
        except OSError as e:
            print(f"fuzz_seeds: skipping {p}: {e}", file=sys.stderr)
            continue
        end = n1_fields(h) if len(h) >= 348 else None
        if end is None:
            continue  # NIfTI-2 originals are rare; the converted ones cover that reader
        name = os.path.relpath(p, data).replace(os.sep, "_")
        _, _, n1 = shrink_n1(h, end)
        with open(os.path.join(out, name + ".n1"), "wb") as f:
            f.write(n1)
        with open(os.path.join(out, name + ".n2"), "wb") as f:
            f.write(to_n2(n1, end))
        count += 2
    print(f"fuzz_seeds: {count} seeds from {len(paths)} NIfTI files in {data} -> {out}")


if __name__ == "__main__":
    main()
