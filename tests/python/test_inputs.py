"""Arrays and nibabel images into voxfuse: supported dtypes in C and Fortran order give the
same result, a nibabel round trip keeps the affine, bad arrays give clear voxfuse.Errors."""
import os

import nibabel as nib
import numpy as np
import pytest

import voxfuse


def two_blobs(shape=(24, 20, 16), dtype=np.float32, seed=3):
    """Two channels of three regions with noise; x indexes the first axis."""
    rng = np.random.default_rng(seed)
    x = np.arange(shape[0])[:, None, None] * np.ones(shape)
    region = (x > shape[0] / 3).astype(int) + (x > 2 * shape[0] / 3)
    a = 100 + 60 * region + rng.normal(0, 6, shape)
    b = 300 - 50 * region + rng.normal(0, 6, shape)
    return [np.asfortranarray(c).astype(dtype) for c in (a, b)]


OBLIQUE = np.array([[0.0, -1.5, 0.2, 30.0], [1.2, 0.0, 0.0, -40.5], [0.0, 0.1, 2.0, 12.0],
                    [0.0, 0.0, 0.0, 1.0]])


@pytest.mark.parametrize("dtype", [np.uint8, np.int16, np.uint16, np.int32, np.float32])
def test_every_dtype_in_c_and_fortran_order(dtype):
    chans = two_blobs(dtype=dtype)
    f = voxfuse.classify(chans, classes=3, seed=2)
    c = voxfuse.classify([np.ascontiguousarray(a) for a in chans], classes=3, seed=2)
    np.testing.assert_array_equal(f.labels, c.labels)
    np.testing.assert_array_equal(f.probabilities, c.probabilities)
    # A 4-D array with channels last is the same study.
    s = voxfuse.classify(np.stack(chans, axis=-1), classes=3, seed=2)
    np.testing.assert_array_equal(f.labels, s.labels)
    assert sorted(np.unique(f.labels)) == [1, 2, 3]


def test_nibabel_round_trip_keeps_the_affine(scratch):
    chans = two_blobs()
    paths = []
    for i, a in enumerate(chans):
        img = nib.Nifti1Image(a, OBLIQUE)
        img.set_sform(OBLIQUE, 2)
        paths.append(os.path.join(scratch, f"c{i}.nii.gz"))
        nib.save(img, paths[-1])
    c = voxfuse.classify([nib.load(p) for p in paths], classes=3)
    np.testing.assert_allclose(c.affine, OBLIQUE)
    probs, labels = c.to_nibabel()
    assert probs.shape == (24, 20, 16, 3) and labels.shape == (24, 20, 16)
    nib.save(labels, os.path.join(scratch, "labels.nii.gz"))
    back = nib.load(os.path.join(scratch, "labels.nii.gz"))
    np.testing.assert_allclose(back.affine, OBLIQUE, atol=1e-6)
    assert int(back.header["sform_code"]) == 2
    np.testing.assert_array_equal(np.asanyarray(back.dataobj), c.labels)
    # The library's own writer keeps it too.
    c.save(os.path.join(scratch, "out"))
    np.testing.assert_allclose(nib.load(os.path.join(scratch, "out", "prob_1.nii.gz")).affine,
                               OBLIQUE, atol=1e-5)


def test_scaled_nibabel_image_uses_its_raw_voxels_and_slope(scratch):
    chans = two_blobs()
    raw = [np.asfortranarray(np.rint(a)).astype(np.int16) for a in chans]
    paths = []
    for i, a in enumerate(raw):
        img = nib.Nifti1Image(a, np.eye(4))
        img.header.set_slope_inter(0.5, 10)
        paths.append(os.path.join(scratch, f"s{i}.nii"))
        nib.save(img, paths[-1])
    from_images = voxfuse.classify([nib.load(p) for p in paths], classes=3)
    from_paths = voxfuse.classify(paths, classes=3)
    np.testing.assert_array_equal(from_images.labels, from_paths.labels)
    np.testing.assert_allclose(from_images.model.means, from_paths.model.means, rtol=1e-12)
    assert from_images.model.means.min() > 10  # scaled values, not the raw ones


def test_bad_arrays_give_clear_errors():
    a, b = two_blobs()
    cases = [
        ([a[:, :, 0], b[:, :, 0]], r"channels\[0\]: a 2-D array of shape \(24, 20\)"),
        ([a[None], b[None]], r"channels\[0\]: a 4-D array"),
        ([a.astype(np.float64), b], r"channels\[0\]: unsupported dtype float64 .*astype"),
        ([a, b.astype(np.int64)], r"channels\[1\]: unsupported dtype int64"),
        ([a, b.astype(np.complex64)], r"channels\[1\]: unsupported dtype complex64"),
        ([a[::2], b[::2]], r"channels\[0\]: the array is not contiguous"),
        ([a, b[:, :, :8]], r"channels\[1\].*not aligned with channels\[0\]"),
        ([a[:0], b[:0]], r"channels\[0\]: an empty array"),
    ]
    for chans, message in cases:
        with pytest.raises(voxfuse.Error, match=message):
            voxfuse.classify(chans, classes=3)
    nan = a.copy()
    nan[3, 4, 5] = np.nan
    nan[0, 0, 0] = np.inf
    with pytest.raises(voxfuse.Error, match=r"channels\[0\]: 2 non-finite voxel value"):
        voxfuse.classify([nan, b], classes=3)
    with pytest.warns(RuntimeWarning, match="2 voxels with NaN or Inf"):
        c = voxfuse.classify([nan, b], classes=3, nonfinite="exclude")
    assert c.labels[3, 4, 5] == 0
    with pytest.raises(voxfuse.Error, match=r"^mask: .*not aligned|mask.*24 x 20 x 8"):
        voxfuse.classify([a, b], mask=np.ones((24, 20, 8), np.uint8), classes=3)
    with pytest.raises(voxfuse.Error, match="the affine is singular"):
        voxfuse.classify([a, b], affine=np.zeros((4, 4)), spacing=(1, 1, 1), classes=3)
    with pytest.raises(voxfuse.Error, match="voxel spacing 0.000000 is not above 0"):
        voxfuse.classify([a, b], affine=np.zeros((4, 4)), classes=3)
    with pytest.raises(voxfuse.Error, match="no channels|none given"):
        voxfuse.classify([], classes=3)


def test_error_is_value_and_runtime_error():
    assert issubclass(voxfuse.Error, ValueError) and issubclass(voxfuse.Error, RuntimeError)


def test_missing_file_message_equals_the_command(cli, scratch):
    missing = os.path.join(scratch, "missing.nii.gz")
    status, _, err = cli("classify", missing, "-o", scratch)
    assert status != 0 and err.startswith("voxfuse: error: ")
    with pytest.raises(voxfuse.Error) as e:
        voxfuse.classify([missing])
    assert str(e.value) == err.strip()[len("voxfuse: error: "):]
