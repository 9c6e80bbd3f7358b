"""examples/classify_and_render.py on SRI24 (skipped without the shared data): it runs,
and its outputs are there, on the atlas' grid and affine."""
import os
import subprocess
import sys

import nibabel as nib
import numpy as np
import pytest

from conftest import HERE, data_path

pytest.importorskip("matplotlib")
EXAMPLE = os.path.join(HERE, "..", "..", "examples", "classify_and_render.py")


def test_example_writes_its_outputs(scratch):
    t1 = data_path("sri24", "spgr.nii.gz")
    p = subprocess.run([sys.executable, EXAMPLE, "--data", os.path.dirname(t1), "--out", scratch,
                        "--max-iter", "6"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "Dice WM" in p.stdout
    for f in ("labels.nii.gz", "probabilities.nii.gz", "render.png", "t1_render.png",
              "overview.png"):
        assert os.path.getsize(os.path.join(scratch, f)) > 0, f
    labels = nib.load(os.path.join(scratch, "labels.nii.gz"))
    assert labels.shape == (240, 240, 155)
    np.testing.assert_allclose(labels.affine, nib.load(t1).affine, atol=1e-6)
    assert set(np.unique(np.asanyarray(labels.dataobj))) == {0, 1, 2, 3}
