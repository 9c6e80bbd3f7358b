"""voxfuse.render / voxfuse.Scene against `voxfuse render`: the same pixels for probabilities
(composed) and channels (PF-OPP), depth beside RGBA, a scene uploaded once and rendered again,
scene files, and clear errors."""
import json
import os

import numpy as np
import pytest

import voxfuse
from conftest import phantom_channels

mpimg = pytest.importorskip("matplotlib.image")


def cli_png(cli, out, *args):
    status, _, err = cli("render", *args, "-o", out)
    assert status == 0, err
    return np.rint(mpimg.imread(out) * 255).astype(np.uint8)


def test_probabilities_equal_the_command(cli, phantom, scratch):
    want = cli_png(cli, os.path.join(scratch, "cli.png"), "--probs", phantom, "--size", 72, 64)
    r = voxfuse.render(probabilities=phantom, size=(72, 64))
    assert r.rgba.shape == (64, 72, 4) and r.rgba.dtype == np.float32
    np.testing.assert_array_equal(r.to_uint8(), want)
    rgba, depth = r
    assert depth.shape == (64, 72)
    hit = np.isfinite(depth)
    assert hit.any() and (rgba[..., 3][hit] > 0).all()
    r.save(os.path.join(scratch, "py.png"))
    np.testing.assert_array_equal(
        np.rint(mpimg.imread(os.path.join(scratch, "py.png")) * 255).astype(np.uint8), want)


def test_channels_equal_the_command(cli, phantom, scratch):
    files = phantom_channels(phantom)
    want = cli_png(cli, os.path.join(scratch, "cli.png"), *files, "--size", 64, 48,
                   "--azimuth", 60, "--mode", "MF-MPP", "--decision", "proportional")
    r = voxfuse.render(channels=files, size=(64, 48), azimuth=60, mode="MF-MPP",
                       decision="proportional")
    np.testing.assert_array_equal(r.to_uint8(), want)


def test_scene_renders_again_without_uploading(phantom):
    c = voxfuse.classify(phantom_channels(phantom), classes=3)
    scene = voxfuse.Scene(probabilities=c)
    a = scene.render(size=(48, 48), azimuth=0)
    b = scene.render(size=(48, 48), azimuth=90, materials=[(1, 0, 0, 0.3)] * 3)
    assert a.rgba.shape == b.rgba.shape == (48, 48, 4)
    assert not np.array_equal(a.rgba, b.rgba)
    assert scene.render(size=(48, 48), azimuth=0).stats["samples"] > 0
    np.testing.assert_array_equal(scene.render(size=(48, 48), azimuth=0).rgba, a.rgba)
    iso = scene.render(size=(48, 48), mode="iso")
    assert iso.rgba[..., 3].max() > 0


def test_scene_file(phantom, scratch):
    path = os.path.join(scratch, "scene.json")
    with open(path, "w") as f:
        json.dump({"output": {"size": [40, 30]},
                   "clusters": [{"objects": [{"file": p} for p in phantom_channels(phantom)],
                                 "fusion": {"method": "CF-OPP", "decision": "fixed",
                                            "index": 1}}]}, f)
    scene = voxfuse.Scene.from_file(path)
    r = scene.render()
    assert r.rgba.shape == (30, 40, 4) and r.rgba[..., 3].max() > 0
    assert isinstance(scene, voxfuse.SceneFile)
    assert scene.render(downscale=2).rgba.shape == (15, 20, 4)
    assert not np.array_equal(scene.render(frame=1, frames=4).rgba, r.rgba)
    with pytest.raises(voxfuse.Error, match=r"^frame: 4 is not in \[0, 3\]"):
        scene.render(frame=4, frames=4)


def test_render_errors(phantom, scratch):
    files = phantom_channels(phantom)
    with pytest.raises(voxfuse.Error, match="give channels or probabilities"):
        voxfuse.render()
    with pytest.raises(voxfuse.Error, match=r"^size: 0 is outside"):
        voxfuse.render(channels=files, size=(0, 10))
    with pytest.raises(voxfuse.Error, match="mode composed needs probabilities"):
        voxfuse.render(channels=files, mode="composed")
    with pytest.raises(voxfuse.Error, match=r"tfs: 1 transfer functions for 3 channels"):
        voxfuse.render(channels=files, tfs=[[[0, 1, 1, 1, 0], [100, 1, 1, 1, 1]]])
    with pytest.raises(voxfuse.Error, match="decision: expr"):
        voxfuse.render(channels=files, mode="PF-OPP", decision="expr:p9 > 1 ? 1 : 2")
    bad = os.path.join(scratch, "bad.json")
    with open(bad, "w") as f:
        f.write('{"clusters": [{"fusion": {"method": "PFX"}}]}')
    with pytest.raises(voxfuse.Error, match="bad.json"):
        voxfuse.Scene.from_file(bad)


def test_channels_on_their_own_grids_equal_the_command(cli, phantom, scratch):
    # The second channel's header turned by 10 degrees about z (a new grid in the same world
    # frame): both the module and the command sample it on its own grid.
    files = phantom_channels(phantom)
    turn = os.path.join(scratch, "turn.txt")
    c, s = np.cos(np.radians(10)), np.sin(np.radians(10))
    with open(turn, "w") as f:
        f.write(f"{c} {-s} 0 0\n{s} {c} 0 0\n0 0 1 0\n0 0 0 1\n")
    turned = os.path.join(scratch, "turned.nii.gz")
    status, _, err = cli("convert", files[1], "-o", turned, "--transform", turn)
    assert status == 0, err
    args = [files[0], turned, "--size", 64, 48, "--azimuth", 60, "--mode", "MF-OPP"]
    want = cli_png(cli, os.path.join(scratch, "cli.png"), *args)
    r = voxfuse.render(channels=[files[0], turned], size=(64, 48), azimuth=60, mode="MF-OPP")
    np.testing.assert_array_equal(r.to_uint8(), want)
    assert r.rgba[..., 3].max() > 0
    same = voxfuse.render(channels=files[:2], size=(64, 48), azimuth=60, mode="MF-OPP")
    assert not np.array_equal(same.to_uint8(), want)
