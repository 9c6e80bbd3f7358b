"""voxfuse.classify and its result."""

import json
import warnings
from dataclasses import dataclass

import numpy as np

from . import _voxfuse
from ._inputs import channel_list, name_of, to_volume


@dataclass(frozen=True)
class Model:
    """The fitted mixture in the input's units: K means (K x n), covariances (K x n x n) and
    weights (K), classes ordered as the labels (1..K)."""
    means: np.ndarray
    covariances: np.ndarray
    weights: np.ndarray
    covariance: str


class Classification:
    """What voxfuse.classify returns. Its arrays are read-only views of the library's
    buffers (no copy): probabilities (X, Y, Z, K) float32, labels (X, Y, Z) uint8 (0 outside
    the mask, 1..K inside)."""

    def __init__(self, core, affine, codes, names):
        self._core = core
        self.affine = affine  #: 4 x 4 voxel-to-world matrix (the first channel's)
        self.xform_codes = codes  #: (sform_code, qform_code) of the first channel
        self.channel_names = names

    probabilities = property(lambda self: self._core.probabilities)
    labels = property(lambda self: self._core.labels)
    #: with prob_type u8 / u16: the quantised maps (X, Y, Z, K) uint16, else None
    quantised = property(lambda self: self._core.quantised)
    #: with corrected_channels and a kept bias field: the corrected channels, float32
    corrected = property(lambda self: self._core.corrected)
    classes = property(lambda self: self._core.classes)
    iterations = property(lambda self: self._core.iterations)
    converged = property(lambda self: self._core.converged)
    masked_voxels = property(lambda self: self._core.masked_voxels)
    warnings = property(lambda self: list(self._core.warnings))
    device = property(lambda self: self._core.device)

    @property
    def log_likelihood(self):
        return np.array(self._core.log_likelihood)

    @property
    def model(self):
        m = self._core.model
        return Model(m["means"], m["covariances"], m["weights"], m["covariance"])

    @property
    def report(self):
        """The report as a dict (the command's report.json)."""
        return json.loads(self._core.report)

    def to_nibabel(self):
        """(probabilities, labels) as nibabel Nifti1Images on the input's affine."""
        import nibabel as nib
        out = []
        for data in (self.probabilities, self.labels):
            img = nib.Nifti1Image(np.asarray(data), self.affine)
            img.set_sform(self.affine, int(self.xform_codes[0]) or 1)
            img.set_qform(self.affine, int(self.xform_codes[1]))
            out.append(img)
        return tuple(out)

    def save(self, folder, class_names=()):
        """Writes what `voxfuse classify` writes (prob_<k>.nii.gz, labels.nii.gz, classes.png,
        report.json) into folder; returns the paths."""
        return self._core.write(str(folder), list(class_names))

    def __repr__(self):
        return (f"<voxfuse.Classification K={self.classes}, {self.iterations} iterations"
                f"{'' if self.converged else ' (not converged)'}, "
                f"{self.masked_voxels} voxels, grid {self.labels.shape}>")


def classify(channels, mask=None, classes=3, *, covariance="diag", weighting="prior",
             strength=0.97, connectivity=26, include_self=False, distance_weighted=True,
             max_iterations=100, tolerance=1e-5, seed=1, init="best", init_channel=None,
             init_subsample=60000, init_restarts=4, init_means=None, bias="auto", bias_order=3,
             bias_field="shared", outliers="auto", lesion_channel=None, partial_volume="auto",
             ensemble="marginal", corrected_channels=False, prob_type="f32", auto_range=(2, 8),
             affine=None, spacing=None, nonfinite="error", names=None, device=None,
             progress=None):
    """Classifies aligned channels into `classes` tissue probabilities (neighbourhood-weighted
    Gaussian mixture fitted by EM), as `voxfuse classify` does.

    channels: one volume or a list (arrays [x, y, z], nibabel images, file names), or a 4-D
    array with channels on its last axis. mask: a volume (non-zero inside); None: voxels
    where any channel is non-zero. classes: 1..16 or "auto" (smallest ICL over auto_range).
    The other options are the command's (`voxfuse classify --help`), init_channel and
    lesion_channel 0-based.
    affine / spacing place plain arrays (default: identity, 1 mm). nonfinite: "error" refuses
    NaN / inf voxels, "exclude" leaves them out of the mask (with a warning) as the command
    does. progress(iteration, log_likelihood) is called after every E-step of the fit (with
    ensemble="refit", of the whole study's fit, not of its subsets'); an exception it raises
    stops the fit. Returns a Classification.
    """
    if nonfinite not in ("error", "exclude"):
        raise _voxfuse.Error(f"nonfinite: \"{nonfinite}\" (error or exclude)")
    items = channel_list(channels)
    vols, first_affine, codes = [], None, (1, 1)
    for i, x in enumerate(items):
        what = f"channels[{i}]" if len(items) > 1 or isinstance(channels, (list, tuple)) \
            else "channels"
        v, a = to_volume(x, what, affine, spacing, nonfinite)
        if first_affine is None:
            first_affine, codes = a, v.xform_codes
        vols.append(v)
    m = None
    if mask is not None:
        m, _ = to_volume(mask, "mask", affine, spacing, "error")
    if names is None:
        names = [name_of(x, i) for i, x in enumerate(items)]
    options = dict(classes=classes, auto_range=tuple(auto_range), covariance=covariance,
                   weighting=weighting, strength=strength, connectivity=connectivity,
                   include_self=include_self, distance_weighted=distance_weighted,
                   max_iterations=max_iterations, tolerance=tolerance, seed=seed,
                   init_subsample=init_subsample, init_restarts=init_restarts, init=init,
                   init_channel=init_channel,
                   init_means=None if init_means is None else np.asarray(
                       init_means, dtype=np.float64).tolist(),
                   bias=bias, bias_order=bias_order, bias_field=bias_field,
                   corrected_channels=corrected_channels, outliers=outliers,
                   lesion_channel=lesion_channel, partial_volume=partial_volume,
                   ensemble=ensemble, prob_type=prob_type)
    core = _voxfuse.classify(vols, list(names), m, options, device, progress)
    for w in core.warnings:
        warnings.warn(w, RuntimeWarning, stacklevel=2)
    return Classification(core, first_affine, codes, list(names))
