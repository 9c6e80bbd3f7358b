"""voxfuse.classify against the command: the same labels and probabilities on the phantom and
on SRI24, from nibabel images and from file names; the model and report as Python objects; the
progress callback; the GIL released while the device works."""
import json
import os
import threading

import nibabel as nib
import numpy as np
import pytest

import voxfuse
from conftest import data_path, phantom_channels

# The same library on the same device: the command's and the module's results agree to
# float rounding (declared tolerance on probabilities; labels must be equal).
PROB_TOL = 1e-6


def cli_classify(cli, files, out, *args):
    status, _, err = cli("classify", *files, "-o", out, *args)
    assert status == 0, err
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    labels = np.asanyarray(nib.load(os.path.join(out, "labels.nii.gz")).dataobj)
    probs = [np.asanyarray(nib.load(os.path.join(out, f"prob_{k + 1}.nii.gz")).dataobj)
             for k in range(report["classes"])]
    return labels, np.stack(probs, axis=-1), report


def assert_same(c, labels, probs, report):
    assert c.classes == report["classes"]
    assert c.labels.shape == labels.shape
    np.testing.assert_array_equal(c.labels, labels)
    np.testing.assert_allclose(c.probabilities, probs, rtol=0, atol=PROB_TOL)
    assert c.iterations == report["iterations"]


def test_phantom_equals_cli_from_nibabel_images(cli, phantom, scratch):
    files = phantom_channels(phantom)
    mask = os.path.join(phantom, "mask.nii.gz")
    labels, probs, report = cli_classify(cli, files, scratch, "--classes", 4, "--mask", mask)
    c = voxfuse.classify([nib.load(f) for f in files], mask=nib.load(mask), classes=4)
    assert_same(c, labels, probs, report)
    assert c.report["classes"] == 4
    m = c.model
    assert m.means.shape == (4, 3) and m.covariances.shape == (4, 3, 3)
    assert m.weights.shape == (4,) and abs(float(m.weights.sum()) - 1) < 1e-6
    np.testing.assert_allclose(m.means, [k["mean"] for k in report["model"]], rtol=1e-9)


def test_phantom_equals_cli_from_arrays_and_paths(cli, phantom, scratch):
    files = phantom_channels(phantom)
    labels, probs, report = cli_classify(cli, files, scratch, "--classes", 3)
    imgs = [nib.load(f) for f in files]
    # Arrays in C order (a transposed copy is made) and the file names (the library reads them).
    arrays = [np.ascontiguousarray(np.asanyarray(i.dataobj)) for i in imgs]
    assert not arrays[0].flags.f_contiguous
    from_arrays = voxfuse.classify(arrays, affine=imgs[0].affine,
                                   spacing=imgs[0].header.get_zooms()[:3])
    from_paths = voxfuse.classify(files)
    assert_same(from_arrays, labels, probs, report)
    assert_same(from_paths, labels, probs, report)


def test_sri24_equals_cli(cli, scratch):
    files = [data_path("sri24", f"{n}.nii.gz") for n in ("spgr", "erly", "late")]
    args = ["--classes", 3, "--init", "channel", "--max-iter", 8]
    labels, probs, report = cli_classify(cli, files, scratch, *args)
    c = voxfuse.classify([nib.load(f) for f in files], classes=3, init="channel",
                         max_iterations=8)
    assert_same(c, labels, probs, report)
    assert c.labels.shape == (240, 240, 155)
    np.testing.assert_array_equal(c.affine, nib.load(files[0]).affine)


def test_progress_callback_and_its_exception(phantom):
    files = phantom_channels(phantom)
    seen = []
    c = voxfuse.classify(files, classes=3, init="kmeans",
                         progress=lambda it, ll: seen.append((it, ll)))
    assert len(seen) >= c.iterations and seen[-1][0] == c.iterations
    assert all(np.isfinite(ll) for _, ll in seen)

    class Stop(Exception):
        pass

    def stop(it, ll):
        if it == 2:
            raise Stop("enough")

    with pytest.raises(Stop, match="enough"):
        voxfuse.classify(files, classes=3, init="kmeans", progress=stop)


def test_gil_is_released_during_device_work(phantom):
    files = phantom_channels(phantom)
    ticks, running = [0], [True]

    def count():
        while running[0]:
            ticks[0] += 1

    t = threading.Thread(target=count)
    t.start()
    try:
        before = ticks[0]
        voxfuse.classify(files, classes=3, init="kmeans", max_iterations=20)
        during = ticks[0] - before
    finally:
        running[0] = False
        t.join()
    # With the GIL held through EM the other thread would barely run; it ran throughout.
    assert during > 10000


def test_results_are_read_only_views(phantom):
    c = voxfuse.classify(phantom_channels(phantom), classes=3)
    p = c.probabilities
    assert p.dtype == np.float32 and p.shape == (40, 36, 48, 3) and p.flags.f_contiguous
    assert not p.flags.writeable and p.base is not None
    assert c.labels.dtype == np.uint8 and c.labels.max() == 3
    inside = c.labels > 0
    np.testing.assert_allclose(p[inside].sum(axis=-1), 1, atol=1e-5)


def test_save_writes_the_command_files(phantom, scratch):
    c = voxfuse.classify(phantom_channels(phantom), classes=3)
    files = c.save(scratch)
    names = sorted(os.path.basename(f) for f in files)
    assert names == ["classes.png", "labels.nii.gz", "prob_1.nii.gz", "prob_2.nii.gz",
                     "prob_3.nii.gz", "report.json"]
    np.testing.assert_array_equal(
        np.asanyarray(nib.load(os.path.join(scratch, "labels.nii.gz")).dataobj), c.labels)


def test_option_errors_are_voxfuse_errors(phantom):
    files = phantom_channels(phantom)
    with pytest.raises(voxfuse.Error, match=r"^classes: 17 is outside \[1, 16\]"):
        voxfuse.classify(files, classes=17)
    with pytest.raises(ValueError, match="covariance"):
        voxfuse.classify(files, covariance="round")
    with pytest.raises(RuntimeError, match="init_channel: 5"):
        voxfuse.classify(files, init_channel=5)
    with pytest.raises(TypeError):
        voxfuse.classify(files, no_such_option=1)
    with pytest.raises(RuntimeError, match="partial_volume"):
        voxfuse.classify(files, partial_volume="sometimes")
    with pytest.raises(RuntimeError, match="lesion_channel: 3"):
        voxfuse.classify(files, outliers="on", lesion_channel=3)


def test_outlier_and_partial_volume_options_equal_cli(cli, phantom, scratch):
    files = phantom_channels(phantom)
    mask = os.path.join(phantom, "mask.nii.gz")
    labels, probs, report = cli_classify(cli, files, scratch, "--classes", 4, "--mask", mask,
                                         "--outliers", "on", "--lesion-channel", 3,
                                         "--partial-volume", "off")
    c = voxfuse.classify(files, mask=mask, classes=4, outliers="on", lesion_channel=2,
                         partial_volume="off")
    assert_same(c, labels, probs, report)
    assert c.report["options"]["partial_volume"] == "off"
    assert "outlier" in c.report


def test_ensemble_option_equals_cli(cli, phantom, scratch):
    files = phantom_channels(phantom)
    mask = os.path.join(phantom, "mask.nii.gz")
    labels, probs, report = cli_classify(cli, files, scratch, "--classes", 4, "--mask", mask,
                                         "--outliers", "off", "--ensemble", "refit")
    c = voxfuse.classify(files, mask=mask, classes=4, outliers="off", ensemble="refit")
    assert_same(c, labels, probs, report)
    assert c.report["options"]["ensemble"] == "refit"
    assert [m["used"] for m in c.report["ensemble"]] == [True, True, True]


def test_threads_share_one_device(phantom):
    files = phantom_channels(phantom)
    alone = voxfuse.classify(files, classes=3, init="kmeans")
    out = [None, None]

    def work(i):
        out[i] = voxfuse.classify(files, classes=3, init="kmeans")

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for c in out:
        np.testing.assert_array_equal(c.labels, alone.labels)
        np.testing.assert_array_equal(c.probabilities, alone.probabilities)
