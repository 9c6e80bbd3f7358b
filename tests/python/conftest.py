"""Fixtures of the Python package's tests: the command (VOXFUSE_CLI) to compare with, the
shared data folder, scratch folders in the build tree, and one small phantom study."""
import os
import shutil
import subprocess
import tempfile

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
CLI = os.environ.get("VOXFUSE_CLI", os.path.join(HERE, "..", "..", "build", "bin", "voxfuse"))
DATA = os.environ.get("VOXFUSE_DATA_DIR", os.path.join(HERE, "..", "..", "..", "shared", "data"))
TMP = os.path.abspath(os.environ.get("VOXFUSE_TEST_TMP", tempfile.gettempdir()))


def run_cli(*args):
    """Runs the command; returns (exit status, stdout, stderr)."""
    p = subprocess.run([CLI, "-q", *map(str, args)], capture_output=True, text=True)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture
def cli():
    if not os.access(CLI, os.X_OK):
        pytest.skip(f"the command {CLI} is not built")
    return run_cli


@pytest.fixture
def scratch():
    """A fresh folder under VOXFUSE_TEST_TMP, removed after the test."""
    os.makedirs(TMP, exist_ok=True)
    folder = tempfile.mkdtemp(prefix="py_", dir=TMP)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(scope="session")
def phantom():
    """A small three-phase kidney phantom written by the command: its folder."""
    if not os.access(CLI, os.X_OK):
        pytest.skip(f"the command {CLI} is not built")
    os.makedirs(TMP, exist_ok=True)
    folder = tempfile.mkdtemp(prefix="py_phantom_", dir=TMP)
    out = os.path.join(folder, "ph")
    status, _, err = run_cli("phantom", "--dims", 40, 36, 48, "--noise", 20, "-o", out)
    assert status == 0, err
    yield out
    shutil.rmtree(folder, ignore_errors=True)


def phantom_channels(folder):
    return [os.path.join(folder, f"{p}.nii.gz") for p in ("unenhanced", "nephrographic", "excretory")]


def data_path(*parts):
    """A file of the shared data, or a skip saying it is absent."""
    p = os.path.join(DATA, *parts)
    if not os.path.exists(p):
        pytest.skip(f"shared data not found: {p} (tests that read real data skip without it)")
    return p
