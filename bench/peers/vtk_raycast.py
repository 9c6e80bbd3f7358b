#!/usr/bin/python3
"""VTK's vtkFixedPointVolumeRayCastMapper on the scene bench_render's "sri24-t1" case renders:
SRI24 spgr (T1), 512x512, camera fitted to the volume (azimuth 30, elevation 15, view angle
30), the same piecewise-linear colour/opacity TF (300..800), sample distance 0.5 mm (0.5
voxel), opacity unit distance 1 mm, Phong shading ka 0.25, kd 0.75, ks 0.25, power 24, one
headlight. Prints one JSON object. Run offscreen:

    xvfb-run -a /usr/bin/python3 bench/peers/vtk_raycast.py [--reps N] [--size W]
        [--front [--front-steps 0.25,0.5,1,2]]

--front (the benchmark suite's rendering front): first a reference at sample distance
0.05 mm, then each --front-steps distance; for each, ms per frame over --reps turned views
and, at the starting view, RMSE and SSIM against VTK's own reference (image_metrics.py, the
definitions bench_render --front uses). SRI24's voxels are 1 mm, so mm = voxels here.
"""
import argparse
import json
import os
import statistics
import time

import numpy as np
import vtk

import image_metrics


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--no-shading", action="store_true")
    ap.add_argument("--front", action="store_true")
    ap.add_argument("--front-steps", default="0.25,0.5,1,2")
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--data", default=os.environ.get(
        "VOXFUSE_DATA", os.path.join(here, "..", "..", "..", "shared", "data")))
    a = ap.parse_args()
    path = os.path.join(a.data, "sri24", "spgr.nii.gz")
    if not os.path.exists(path):
        raise SystemExit(f"vtk_raycast: {path} not found (set VOXFUSE_DATA)")

    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(path)
    reader.Update()
    # The mapper wants 1- or 2-byte scalars or float; int16 is used as it is.
    img = reader.GetOutput()

    colour = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    for v, r, g, b, al in [(300, 0, 0, 0, 0), (550, 0.8, 0.5, 0.3, 0.05), (800, 1, 1, 0.9, 0.3)]:
        colour.AddRGBPoint(v, r, g, b)
        opacity.AddPoint(v, al)
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(colour)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(1.0)
    prop.SetInterpolationTypeToLinear()
    if not a.no_shading:
        prop.ShadeOn()
        prop.SetAmbient(0.25)
        prop.SetDiffuse(0.75)
        prop.SetSpecular(0.25)
        prop.SetSpecularPower(24)

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(img)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetLockSampleDistanceToInputSpacing(0)
    mapper.SetSampleDistance(0.5)
    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    ren = vtk.vtkRenderer()
    ren.AddVolume(volume)
    ren.SetBackground(0, 0, 0)
    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetSize(a.size, a.size)
    win.AddRenderer(ren)
    ren.ResetCamera()
    cam = ren.GetActiveCamera()
    cam.Azimuth(30)
    cam.Elevation(15)
    cam.OrthogonalizeViewUp()

    if a.front:
        print(json.dumps(front(a, win, cam, mapper, img, path), indent=2))
        return
    win.Render()  # warm-up: gradients and their normal encoding are computed here
    times = []
    for _ in range(a.reps):
        cam.Azimuth(7)
        t0 = time.perf_counter()
        win.Render()
        times.append((time.perf_counter() - t0) * 1e3)
    print(json.dumps({
        "peer": "vtkFixedPointVolumeRayCastMapper",
        "vtk": vtk.vtkVersion.GetVTKVersion(),
        "volume": path, "dims": list(img.GetDimensions()),
        "size": [a.size, a.size], "sample_distance_mm": 0.5,
        "shading": not a.no_shading,
        "threads": mapper.GetNumberOfThreads(),
        "ms": {"min": round(min(times), 1), "median": round(statistics.median(times), 1),
               "n": len(times)},
    }, indent=2))


def grab(win):
    """The window's RGB as floats in [0, 1] (8-bit values / 255), rows bottom-up."""
    from vtk.util.numpy_support import vtk_to_numpy
    f = vtk.vtkWindowToImageFilter()
    f.SetInput(win)
    f.SetInputBufferTypeToRGB()
    f.ReadFrontBufferOff()
    f.Update()
    out = f.GetOutput()
    w, h, _ = out.GetDimensions()
    rgb = vtk_to_numpy(out.GetPointData().GetScalars()).reshape(h, w, -1)
    return rgb[..., :3].astype(np.float64) / 255.0


def front(a, win, cam, mapper, img, path):
    mapper.SetSampleDistance(0.05)
    win.Render()  # warm-up
    t0 = time.perf_counter()
    win.Render()
    ref_ms = (time.perf_counter() - t0) * 1e3
    reference = grab(win)
    runs = []
    for d in [float(x) for x in a.front_steps.split(",")]:
        mapper.SetSampleDistance(d)
        win.Render()
        im = grab(win)
        err = {"rmse": round(image_metrics.rmse(im, reference), 6),
               "ssim": round(image_metrics.ssim(im, reference), 6)}
        times = []
        for _ in range(a.reps):
            cam.Azimuth(7)
            t = time.perf_counter()
            win.Render()
            times.append((time.perf_counter() - t) * 1e3)
        cam.Azimuth(-7 * a.reps)
        runs.append(dict(sample_distance_mm=d, ms={"min": round(min(times), 1),
                         "median": round(statistics.median(times), 1), "n": len(times)}, **err))
    return {"peer": "vtkFixedPointVolumeRayCastMapper", "vtk": vtk.vtkVersion.GetVTKVersion(),
            "volume": path, "dims": list(img.GetDimensions()), "size": [a.size, a.size],
            "shading": not a.no_shading, "threads": mapper.GetNumberOfThreads(),
            "reference": {"sample_distance_mm": 0.05, "ms": round(ref_ms, 1)}, "front": runs}


if __name__ == "__main__":
    main()
