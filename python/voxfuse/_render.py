"""voxfuse.Scene, voxfuse.render and the rendered picture."""

import os

import numpy as np

from . import _voxfuse
from ._classify import Classification
from ._inputs import channel_list, name_of, to_volume


class Rendering:
    """A rendered picture: rgba (H, W, 4) float32, straight colour in linear [0, 1], row 0
    at the top; depth (H, W) float32 in mm (inf where no ray stopped) or None. Unpacks as
    (rgba, depth)."""

    def __init__(self, core, stats):
        self._core = core
        self.stats = stats  #: device time (ms), samples, whether 3D images / packets ran

    rgba = property(lambda self: self._core.rgba)
    depth = property(lambda self: self._core.depth)

    def __iter__(self):
        return iter((self.rgba, self.depth))

    def to_uint8(self):
        """RGBA as uint8 (H, W, 4), quantised as the command's PNG (NaN as 0)."""
        x = np.clip(np.nan_to_num(np.asarray(self.rgba, dtype=np.float64), nan=0.0), 0, 1)
        return np.floor(x * 255.0 + 0.5).astype(np.uint8)

    def save(self, path):
        """Writes PNG (8-bit), TIFF (16-bit) or EXR (float RGBA + depth) by extension."""
        self._core.write(os.fspath(path))


def _probability_inputs(probabilities):
    """(volumes, names) of probabilities: a Classification, a 4-D array (classes last), a
    list of volumes or a folder of probability maps."""
    if isinstance(probabilities, Classification):
        p = probabilities.probabilities
        vols = [np.asfortranarray(p[..., k]) for k in range(p.shape[3])]
        return vols, [str(k + 1) for k in range(p.shape[3])], probabilities.affine
    if isinstance(probabilities, (str, os.PathLike)) and os.path.isdir(probabilities):
        files = _voxfuse.probability_files(os.fspath(probabilities))
        return files, [_voxfuse.tissue_of(f) for f in files], None
    if isinstance(probabilities, np.ndarray) and probabilities.ndim == 4:
        k = probabilities.shape[3]
        return ([np.asfortranarray(probabilities[..., i]) for i in range(k)],
                [str(i + 1) for i in range(k)], None)
    items = channel_list(probabilities)
    names = []
    for i, x in enumerate(items):
        n = name_of(x, i)
        names.append(_voxfuse.tissue_of(n + ".nii") if not n.startswith("channel_") else str(i + 1))
    return items, names, None


class Scene:
    """Volumes uploaded to the device once and rendered with any settings.

    Scene(channels=...) renders channels through transfer functions (the fusion methods,
    default PF-OPP); Scene(probabilities=...) renders tissue probabilities with materials
    (composed, gradient, class, iso; default composed), e.g. a Classification.
    Scene.from_file(path) renders a scene file (the command's JSON scenes).
    """

    def __init__(self, channels=None, probabilities=None, *, names=None, affine=None,
                 spacing=None, device=None):
        if (channels is None) == (probabilities is None):
            raise _voxfuse.Error("render: give channels or probabilities (one of them)")
        if channels is not None:
            items, default_names = channel_list(channels), None
            default_names = [name_of(x, i) for i, x in enumerate(items)]
        else:
            items, default_names, a = _probability_inputs(probabilities)
            if a is not None and affine is None:
                affine = a
        what = "channels" if channels is not None else "probabilities"
        vols = []
        for i, x in enumerate(items):
            v, _ = to_volume(x, f"{what}[{i}]", affine, spacing, "error")
            vols.append(v)
        self.names = list(names) if names is not None else default_names
        self._core = _voxfuse.Renderer(vols, self.names, probabilities is not None, device)

    @staticmethod
    def from_file(path, device=None):
        """A scene file (JSON: clusters of objects, fusion, cameras; docs/scenes.md), its
        relative paths resolved against its folder: a SceneFile."""
        return SceneFile(path, device)

    def render(self, *, size=(512, 512), mode=None, decision="max", weights=(), index=0,
               materials=None, tfs=None, azimuth=150.0, elevation=20.0, fov=30.0, zoom=1.0,
               distance=0.0, fit="occupied", ortho=False, step=0.5, iso=0.5, shading=True,
               shading_model="phong", gradient="sobel", gradient_on_the_fly=False,
               gradient_norm=False, sampling="auto", grey=False, depth_cue=0.0,
               early_termination=True, background=(0.0, 0.0, 0.0, 1.0)):
        """Renders one picture; the settings are `voxfuse render`'s (same defaults).

        materials: (r, g, b, alpha) per probability volume; tfs: per channel a list of
        [value, r, g, b, a] points, JSON text or a file.
        """
        settings = dict(size=tuple(size), mode=mode, decision=decision,
                        weights=[float(w) for w in weights], index=index,
                        materials=None if materials is None else [list(m) for m in materials],
                        tfs=None if tfs is None else [t if isinstance(t, str) else
                                                      [list(p) for p in t] for t in tfs],
                        azimuth=azimuth, elevation=elevation, fov=fov, zoom=zoom,
                        distance=distance, fit=fit, ortho=ortho, step=step, iso=iso,
                        shading=shading,
                        shading_model=shading_model, gradient=gradient,
                        gradient_on_the_fly=gradient_on_the_fly, gradient_norm=gradient_norm,
                        sampling=sampling, grey=grey, depth_cue=depth_cue,
                        early_termination=early_termination, background=list(background))
        img = self._core.render(settings)
        return Rendering(img, self._core.stats)


class SceneFile:
    """A scene file read, checked and uploaded once (voxfuse.Scene.from_file)."""

    def __init__(self, path, device=None):
        path = os.fspath(path)
        try:
            with open(path, encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise _voxfuse.Error(f"{path}: cannot read: {e.strerror}") from None
        self.path = path
        self._core = _voxfuse.SceneFile(text, path, os.path.dirname(os.path.abspath(path)),
                                        device)

    @property
    def output(self):
        """The scene's output file (resolved against its folder), or ""."""
        return self._core.output

    def render(self, frame=0, frames=1, downscale=1):
        """The scene's picture; frame of frames: a turntable position (the azimuth advanced
        by 360 * frame / frames degrees); downscale 2 or 4: a preview at that fraction of the
        size with a doubled step."""
        img = self._core.render(frame, frames, downscale)
        return Rendering(img, self._core.stats)


def render(channels=None, probabilities=None, *, names=None, affine=None, spacing=None,
           device=None, **settings):
    """One picture of channels or probabilities: Scene(...).render(**settings)."""
    scene = Scene(channels, probabilities, names=names, affine=affine, spacing=spacing,
                  device=device)
    return scene.render(**settings)
