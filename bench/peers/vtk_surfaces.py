#!/usr/bin/python3
"""VTK's iso-surface extraction on the probability maps bench_surfaces measures: for each
prob_<k>.nii[.gz] of a folder, vtkFlyingEdges3D and vtkMarchingCubes at iso 0.5 (normals on,
gradients and scalars off, as voxfuse outputs positions and normals). The maps are read with
nibabel and handed to VTK as float32 probabilities (scl_slope applied), the values voxfuse's
extraction gets; reading is not timed. Prints one JSON object: per map and filter the median
and minimum ms over --reps timed Update() calls after one warm-up, and the triangle count.

    /usr/bin/python3 bench/peers/vtk_surfaces.py PROBS_DIR [--reps N] [--iso 0.5]

Run with Debian's interpreter (python3-vtk9, python3-nibabel), not the python3 on PATH.
VTK's SMP backend and thread count are recorded (Debian's VTK 9.1: TBB, every core).
"""
import argparse
import glob
import json
import os
import re
import statistics
import sys
import time

import nibabel as nib
import numpy as np
import vtk
from vtk.util import numpy_support


def image_of(path):
    img = nib.load(path)
    a = np.asarray(img.dataobj, dtype=np.float32)
    a = a.reshape(a.shape[:3])
    # VTK's scalars are x fastest: Fortran order of nibabel's a[i, j, k].
    flat = np.ascontiguousarray(a.transpose(2, 1, 0)).ravel()
    data = vtk.vtkImageData()
    data.SetDimensions(*a.shape)
    zooms = img.header.get_zooms()[:3]
    data.SetSpacing(*[float(z) for z in zooms])
    arr = numpy_support.numpy_to_vtk(flat, deep=True, array_type=vtk.VTK_FLOAT)
    arr.SetName("probability")
    data.GetPointData().SetScalars(arr)
    return data, a.shape


def timed(make, data, iso, reps):
    f = make()
    f.SetInputData(data)
    f.SetValue(0, iso)
    f.ComputeNormalsOn()
    f.ComputeGradientsOff()
    f.ComputeScalarsOff()
    times = []
    for i in range(reps + 1):
        f.Modified()
        t0 = time.perf_counter()
        f.Update()
        dt = time.perf_counter() - t0
        if i:  # the first call warms up
            times.append(dt * 1e3)
    out = f.GetOutput()
    return {"median_ms": round(statistics.median(times), 2), "min_ms": round(min(times), 2),
            "n": len(times), "triangles": out.GetNumberOfCells(),
            "vertices": out.GetNumberOfPoints()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("probs", help="folder with prob_<k>.nii[.gz] (voxfuse classify's output)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--iso", type=float, default=0.5)
    a = ap.parse_args()
    if a.reps < 1:
        raise SystemExit("vtk_surfaces: --reps must be at least 1")
    paths = glob.glob(os.path.join(a.probs, "prob_*.nii*"))
    key = lambda p: int(re.search(r"prob_(\d+)", os.path.basename(p)).group(1))
    paths = sorted((p for p in paths if re.search(r"prob_\d+\.nii", p)), key=key)
    if not paths:
        raise SystemExit(f"vtk_surfaces: no prob_<k>.nii[.gz] in {a.probs}")
    maps = []
    for p in paths:
        data, shape = image_of(p)
        print(f"vtk_surfaces: {os.path.basename(p)}", file=sys.stderr)
        maps.append({"name": "prob_%d" % key(p), "grid": list(shape),
                     "flying_edges": timed(vtk.vtkFlyingEdges3D, data, a.iso, a.reps),
                     "marching_cubes": timed(vtk.vtkMarchingCubes, data, a.iso, a.reps)})
    print(json.dumps({"peer": "vtk_surfaces", "vtk": vtk.vtkVersion.GetVTKVersion(),
                      "smp_backend": vtk.vtkSMPTools.GetBackend(),
                      "threads": vtk.vtkSMPTools.GetEstimatedNumberOfThreads(),
                      "iso": a.iso, "units": "ms per Update()", "maps": maps}, indent=1))


if __name__ == "__main__":
    main()
