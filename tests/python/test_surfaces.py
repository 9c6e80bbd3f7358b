"""voxfuse.surfaces against `voxfuse surfaces`: the same vertices and faces as its PLY files,
closed meshes per class of a classification, and clear errors."""
import os

import numpy as np
import pytest

import voxfuse


def read_ply(path):
    """The binary PLY `voxfuse surfaces` writes: float x y z nx ny nz, uchar-count faces."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().split("\n")
    nv = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    nf = int(next(h for h in header if h.startswith("element face")).split()[-1])
    props = sum(1 for h in header if h.startswith("property float"))
    v = np.frombuffer(data, "<f4", nv * props, end).reshape(nv, props)
    faces = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<u4", 3)]), nf,
                          end + v.nbytes)
    assert (faces["n"] == 3).all()
    return v[:, :3], faces["i"]


def test_meshes_equal_the_command(cli, phantom, scratch):
    status, _, err = cli("surfaces", phantom, "-o", scratch)
    assert status == 0, err
    meshes = voxfuse.surfaces(phantom)
    assert "background" not in meshes and "cortex" in meshes
    for name, m in meshes.items():
        verts, faces = read_ply(os.path.join(scratch, f"{name}.ply"))
        np.testing.assert_array_equal(m.vertices, verts)
        np.testing.assert_array_equal(m.faces, faces)
        assert m.normals.shape == m.vertices.shape


def test_classification_meshes_are_closed(phantom):
    c = voxfuse.classify([os.path.join(phantom, f"{p}.nii.gz")
                          for p in ("unenhanced", "nephrographic", "excretory")], classes=3)
    done = []
    meshes = voxfuse.surfaces(c, progress=lambda k, n: done.append((k, n)))
    assert list(meshes) == ["1", "2", "3"] and done[-1] == (3, 3.0)
    for m in meshes.values():
        s = m.stats
        assert s["triangles"] > 0 and s["closed_manifold"] and s["volume_mm3"] > 0
        assert m.faces.max() < len(m.vertices) and not m.vertices.flags.writeable
    one = voxfuse.surfaces(c.probabilities[..., 0], affine=c.affine)
    assert one.stats["triangles"] > 0
    small = voxfuse.surfaces(c, simplify=0.5)["1"]
    assert small.stats["triangles"] < meshes["1"].stats["triangles"]


def test_surface_errors():
    ball = np.zeros((10, 10, 10), np.float32)
    ball[3:7, 3:7, 3:7] = 1
    with pytest.raises(voxfuse.Error, match=r"^iso: 1.5 is outside"):
        voxfuse.surfaces(ball, iso=1.5)
    with pytest.raises(voxfuse.Error, match="frame"):
        voxfuse.surfaces(ball, frame="camera")
    with pytest.raises(voxfuse.Error, match="a 2-D array"):
        voxfuse.surfaces(ball[0])
