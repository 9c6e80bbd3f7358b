"""voxfuse: classify aligned multichannel volumes into tissue probabilities and render them.

The Python face of voxfuse's C++ / OpenCL library::

    import nibabel as nib, voxfuse
    t1, t2 = nib.load("t1.nii.gz"), nib.load("t2.nii.gz")
    c = voxfuse.classify([t1, t2], classes=3)       # probabilities, labels, model, report
    picture = voxfuse.render(probabilities=c)       # RGBA (and depth) as NumPy arrays
    meshes = voxfuse.surfaces(c)                    # vertices and faces per class

Volumes are NumPy arrays indexed [x, y, z] (as nibabel's), nibabel images (their affine
kept) or file names (NIfTI, raw, DICOM, read by the library). Failures raise voxfuse.Error
(a ValueError and a RuntimeError) with the command's one-line message. Device work runs with
the GIL released.
"""

from ._voxfuse import Device, Error  # noqa: F401  (the public names)
from . import _voxfuse
from ._classify import Classification, Model, classify  # noqa: F401
from ._render import Rendering, Scene, SceneFile, render  # noqa: F401
from ._surfaces import Mesh, surfaces  # noqa: F401

__version__ = "0.1.0"
__all__ = ["Device", "Error", "devices", "classify", "Classification", "Model", "render",
           "Scene", "SceneFile", "Rendering", "surfaces", "Mesh"]


def devices():
    """Every OpenCL device of every platform (dicts), the one voxfuse picks marked chosen."""
    found = _voxfuse.list_devices()
    try:
        chosen = _voxfuse.chosen_device_index("") if found else -1
    except Error:
        chosen = -1
    for d in found:
        d["chosen"] = d["index"] == chosen
    return found
