"""voxfuse.surfaces: marching cubes of probability volumes, as vertex and face arrays."""

import os

from . import _voxfuse
from ._render import _probability_inputs
from ._inputs import to_volume


class Mesh:
    """An indexed triangle mesh in world millimetres (through the volume's affine):
    vertices (V, 3) float32, normals (V, 3) float32 pointing out of the material, faces
    (F, 3) uint32 wound counter-clockwise seen from outside. Read-only views of the
    library's mesh."""

    def __init__(self, core, name):
        self._core = core
        self.name = name

    vertices = property(lambda self: self._core.vertices)
    normals = property(lambda self: self._core.normals)
    faces = property(lambda self: self._core.faces)

    @property
    def stats(self):
        """vertices, triangles, area_mm2, volume_mm3 (enclosed), closed_manifold, and after
        simplify the triangles before and the largest distance moved (mm)."""
        return self._core.stats

    def save_ply(self, path):
        """Binary PLY as `voxfuse surfaces` writes it."""
        self._core.write_ply(os.fspath(path))

    def __repr__(self):
        s = self.stats
        return f"<voxfuse.Mesh {self.name}: {s['vertices']} vertices, {s['triangles']} triangles>"


def surfaces(probabilities, iso=0.5, *, simplify=0.0, frame="world", skip=("background",),
             names=None, affine=None, spacing=None, device=None, progress=None):
    """The iso-surface of each probability volume, as `voxfuse surfaces` extracts it.

    probabilities: a Classification, a 4-D array (classes last), a list of volumes, a folder
    of probability maps, or one 3-D volume (then one Mesh is returned). simplify: target
    error in mm (0: none). frame: "world" (through the affine) or "scaled" (index x spacing).
    skip: names left out. progress(done, total) after each mesh. Returns {name: Mesh}.
    """
    single = not isinstance(probabilities, (list, tuple)) and not (
        isinstance(probabilities, (str, os.PathLike)) and os.path.isdir(probabilities)) and \
        getattr(probabilities, "ndim", 3) == 3 and not hasattr(probabilities, "probabilities")
    items, default_names, a = _probability_inputs(probabilities)
    if a is not None and affine is None:
        affine = a
    names = list(names) if names is not None else default_names
    if len(names) != len(items):
        raise _voxfuse.Error(f"names: {len(names)} for {len(items)} volumes")
    keep = [i for i, n in enumerate(names) if single or n not in skip]
    if not keep:
        raise _voxfuse.Error("surfaces: every volume is skipped (skip)")
    vols = [to_volume(items[i], f"probabilities[{i}]", affine, spacing, "error")[0] for i in keep]
    meshes = _voxfuse.surfaces(vols, float(iso), float(simplify), frame, device, progress)
    out = {names[i]: Mesh(m, names[i]) for i, m in zip(keep, meshes)}
    return next(iter(out.values())) if single else out
