"""voxfuse.devices() and voxfuse.Device: the command's list and choice, and its message for
a device that is not there."""
import pytest

import voxfuse


def test_devices_lists_the_command_devices(cli):
    found = voxfuse.devices()
    assert found and sum(d["chosen"] for d in found) == 1
    status, out, _ = cli("devices")
    assert status == 0
    for d in found:
        assert d["name"] in out and d["compute_units"] > 0


def test_open_by_name_and_missing_device(cli):
    pocl = [d for d in voxfuse.devices() if "portable" in d["platform"].lower()
            or "pocl" in d["platform"].lower()]
    if not pocl:
        pytest.skip("no PoCL platform")
    dev = voxfuse.Device("pocl")
    assert dev.name == pocl[0]["name"] and "driver" in dev.describe()
    status, _, err = cli("--device", "no-such-device", "devices")
    with pytest.raises(voxfuse.Error) as e:
        voxfuse.Device("no-such-device")
    if status != 0:
        assert str(e.value) == err.strip()[len("voxfuse: error: "):]
