#!/usr/bin/python3
"""voxfuse serve in a real headless Chromium (Debian's chromium, chromium-driver and
python3-selenium): the page loads and draws, a drag rotates the view and the settled frame
is the server's full frame, switching the fusion method and a material's opacity changes the
picture, the saved scene rendered by `voxfuse render` matches the viewer within 1/255 on
99 % of the pixels, and the page without the token is refused.

Usage: test_viewer.py --voxfuse build/bin/voxfuse --out DIR
Exits 77 (CTest's skip) with a message when Chromium, its driver or Selenium is missing.
Screenshots go to DIR.
"""
import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import time
import zlib

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from headless import chrome, served_url  # noqa: E402 (skips without Chromium or Selenium)
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402


def read_png(data):
    """RGBA8 pixels of a non-interlaced 8-bit RGBA PNG (what voxfuse writes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and colour == 6, "expected 8-bit RGBA"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, stride, rows, prev = zlib.decompress(idat), w * 4, [], bytearray(w * 4)
    for y in range(h):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - 4] if i >= 4 else 0
            b, c = prev[i], prev[i - 4] if i >= 4 else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, b"".join(rows)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--voxfuse", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    voxfuse = os.path.abspath(args.voxfuse)
    # A small phantom: channels and tissue fractions.
    subprocess.run([voxfuse, "-q", "phantom", "--dims", "48", "44", "52", "--supersample", "1",
                    "-o", os.path.join(out, "ph")], check=True)
    ph = os.path.join(out, "ph")
    server = subprocess.Popen(
        [voxfuse, "-q", "serve"] + [os.path.join(ph, c + ".nii.gz") for c in
                                    ("unenhanced", "nephrographic", "excretory")] +
        ["--probs", ph, "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    driver = None
    try:
        url = served_url(server, 60)
        assert url, "the server printed no URL: " + server.stderr.read()
        assert url.startswith("http://127.0.0.1:"), url
        driver = chrome(300)

        def state():
            return driver.execute_script("return window.voxfuse")

        def wait_full(after, what, limit=60):
            # The first frame builds the ray caster's programs (minutes on a loaded 2-core
            # machine without a program cache), later ones only render.
            t = time.time()
            while time.time() - t < limit:
                s = state()
                if s["fullFrames"] > after and s["lastPreview"] == 1:
                    time.sleep(0.3)  # let a follow-up request (if any) land
                    s2 = state()
                    if s2["fullFrames"] == s["fullFrames"]:
                        return s2
                time.sleep(0.1)
            raise AssertionError("no full frame after " + what + ": " +
                                 driver.find_element(By.ID, "error").text)

        def wait_until(cond, what, limit=60):
            t = time.time()
            while not cond():
                assert time.time() - t < limit, what + ": " + driver.find_element(By.ID, "error").text
                time.sleep(0.1)

        def shown():
            # The PNG the page shows, as bytes.
            data = driver.execute_async_script(
                "const done = arguments[0];"
                "fetch(document.getElementById('view').src).then(r => r.arrayBuffer())"
                ".then(b => done(Array.from(new Uint8Array(b))));")
            return bytes(data)

        # Without the token: refused.
        base = url.split("?")[0]
        driver.get(base)
        assert "wrong or missing token" in driver.page_source, driver.page_source[:300]
        driver.get(url.replace("token=", "token=x"))
        assert "wrong or missing token" in driver.page_source

        driver.get(url)
        s = wait_full(0, "loading", 400)
        first = shown()
        driver.save_screenshot(os.path.join(out, "viewer_loaded.png"))
        status = driver.find_element(By.ID, "status").text
        assert re.search(r"full \d+ ms", status), status

        # Drag to rotate: previews while moving, then a settled full frame that differs.
        stage = driver.find_element(By.ID, "stage")
        frames = s["frames"]
        ActionChains(driver).move_to_element(stage).click_and_hold().move_by_offset(60, 10) \
            .move_by_offset(60, 20).release().perform()
        s = wait_full(s["fullFrames"], "dragging")
        assert s["frames"] > frames + 1, "a drag drew no preview: %s" % s
        assert s["jpegPreviews"] > 0, "the previews did not come as JPEG: %s" % s
        rotated = shown()
        assert rotated != first, "the drag did not change the picture"
        driver.save_screenshot(os.path.join(out, "viewer_rotated.png"))
        # The settled frame is the server's full frame for the page's view.
        server_frame = bytes(driver.execute_async_script(
            "const done = arguments[0];"
            "fetch(api('frame', {preview: 1}), {method: 'POST', body: JSON.stringify(view())})"
            ".then(r => r.arrayBuffer()).then(b => done(Array.from(new Uint8Array(b))));"))
        assert read_png(server_frame)[2] == read_png(rotated)[2], "settled frame != server frame"

        # Switch the fusion method.
        driver.execute_script(
            "const m = document.getElementById('mode'); m.value = 'MF-MPP';"
            "m.dispatchEvent(new Event('change'));")
        s = wait_full(s["fullFrames"], "switching to MF-MPP", 400)
        fused = shown()
        assert fused != rotated, "the fusion method changed nothing"
        # The transfer-function editor: a point added high on the curve of the first channel
        # (a click on its histogram) makes it more opaque; a ParaView preset recolours it.
        t = time.time()
        while (state().get("histograms") or 0) < 3:
            assert time.time() - t < 60, "no histograms: " + driver.find_element(By.ID, "error").text
            time.sleep(0.1)
        tf_canvas = driver.find_element(By.ID, "tf-canvas")
        ActionChains(driver).move_to_element_with_offset(tf_canvas, 30, -45).click().perform()
        s = wait_full(s["fullFrames"], "editing the transfer function", 400)
        edited = shown()
        assert edited != fused, "the transfer function edit changed nothing"
        driver.execute_script(
            "const m = document.getElementById('tf-preset'); m.value = 'Cool to Warm';"
            "m.dispatchEvent(new Event('change'));")
        s = wait_full(s["fullFrames"], "choosing a preset", 400)
        assert shown() != edited, "the preset changed nothing"
        driver.save_screenshot(os.path.join(out, "viewer_tf.png"))
        # A decision expression: the page starts it valid; one with a syntax error is the
        # server's 400, its message shown on the page; fixed, the frame comes again.
        driver.execute_script(
            "const m = document.getElementById('decision'); m.value = 'expression';"
            "m.dispatchEvent(new Event('change'));")
        s = wait_full(s["fullFrames"], "choosing an expression decision", 400)
        good = driver.execute_script("return document.getElementById('expression').value")
        assert good, "the page gave no starting expression"
        errors = s["errors"]
        driver.execute_script(
            "const e = document.getElementById('expression'); e.value = arguments[0] + ' +';"
            "e.dispatchEvent(new Event('change'));", good)
        wait_until(lambda: state()["errors"] > errors, "a bad expression showed no error", 120)
        message = driver.find_element(By.ID, "error").text
        assert "column" in message, "the expression's error lacks its column: " + message
        driver.execute_script(
            "const e = document.getElementById('expression'); e.value = arguments[0];"
            "e.dispatchEvent(new Event('change'));", good)
        s = wait_full(s["fullFrames"], "fixing the expression", 400)
        assert driver.find_element(By.ID, "error").text == "", "the error stayed after the fix"
        driver.execute_script(
            "const m = document.getElementById('mode'); m.value = 'composed';"
            "m.dispatchEvent(new Event('change'));")
        s = wait_full(s["fullFrames"], "switching to composed", 400)
        composed = shown()
        # A material's opacity.
        names = driver.execute_script("return info.materials.map(m => m.name)")
        k = names.index("cortex")
        driver.execute_script(
            "const o = document.getElementById('opacity-%d'); o.value = 0.9;"
            "o.dispatchEvent(new Event('input'));" % k)
        s = wait_full(s["fullFrames"], "changing cortex opacity")
        opaque = shown()
        assert opaque != composed, "the material's opacity changed nothing"
        driver.save_screenshot(os.path.join(out, "viewer_composed.png"))

        # Linked slices: drawn through the middle voxel at load; a click in the 3D view picks
        # the first opaque point and moves them there; a click in a slice moves the cursor
        # within that slice's plane.
        wait_until(lambda: state()["slicesDrawn"] >= 3, "the slices were not drawn")
        before = state()["cursor"]
        drawn = state()["slicesDrawn"]
        ActionChains(driver).move_to_element(stage).click().perform()
        wait_until(lambda: state()["picks"] >= 1, "the click picked nothing")
        picked = state()["lastPick"]
        assert picked["hit"], picked
        assert picked["label"] not in (None, "background"), picked
        wait_until(lambda: state()["slicesDrawn"] >= drawn + 3, "the slices did not follow the pick")
        assert state()["cursor"] == picked["voxel"] != before, (state()["cursor"], picked, before)
        readout = driver.find_element(By.ID, "readout").text
        assert "voxel (" in readout and "label " in readout, readout
        assert driver.find_element(By.ID, "marker").is_displayed(), "no 3D cursor after the pick"
        drawn = state()["slicesDrawn"]
        axial = driver.find_element(By.ID, "slice-2")
        ActionChains(driver).move_to_element_with_offset(axial, -25, -25).click().perform()
        wait_until(lambda: state()["slicesDrawn"] >= drawn + 3, "a click in a slice moved nothing")
        moved = state()["cursor"]
        assert moved[2] == picked["voxel"][2] and moved[:2] != picked["voxel"][:2], (moved, picked)
        driver.save_screenshot(os.path.join(out, "viewer_slices.png"))

        # Save the scene; the CLI renders it like the viewer.
        driver.execute_script("window.voxfuse.savedScene = null; saveScene();")
        t = time.time()
        while driver.execute_script("return window.voxfuse.savedScene") is None:
            assert time.time() - t < 30, "the scene was not saved"
            time.sleep(0.1)
        scene = driver.execute_script("return window.voxfuse.savedScene")
        json.loads(scene)
        with open(os.path.join(out, "saved.json"), "w") as f:
            f.write(scene)
        subprocess.run([voxfuse, "-q", "render", os.path.join(out, "saved.json"), "-o",
                        os.path.join(out, "cli.png")], check=True)
        with open(os.path.join(out, "cli.png"), "rb") as f:
            w1, h1, a = read_png(f.read())
        w2, h2, b = read_png(opaque)
        assert (w1, h1) == (w2, h2), ((w1, h1), (w2, h2))
        off = sum(1 for p in range(0, len(a), 4)
                  if max(abs(a[p + i] - b[p + i]) for i in range(4)) > 1)
        assert off <= (len(a) // 4) // 100, "%d of %d pixels differ" % (off, len(a) // 4)
        print("viewer: ok (%s; %d frames, %d full; picked voxel %s; saved scene within 1/255 on "
              "%d of %d pixels)"
              % (driver.find_element(By.ID, "status").text, state()["frames"],
                 state()["fullFrames"], picked["voxel"], len(a) // 4 - off, len(a) // 4))
    finally:
        if driver:
            driver.quit()
        server.terminate()
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            server.kill()


if __name__ == "__main__":
    main()
