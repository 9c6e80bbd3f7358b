#!/usr/bin/python3
"""bench/viewer: `voxfuse serve` as a user meets it, in a real headless Chromium (Debian's
chromium, chromium-driver, python3-selenium): per fusion mode, the page is dragged for a few
seconds (mouse events every 16 ms, as a 60 Hz pointer) and then set to the six anatomical
views (six settled full frames). The page logs every frame it paints; this prints, per mode
and preview factor, the medians of request to paint (what the user sees), request to the
last byte received, the server's render and encoding times, and the bytes, as JSON.

usage: bench_viewer.py --voxfuse build/bin/voxfuse [--data ../shared/data] [--seconds 6]
                       [--modes PF-OPP,MF-MPP] [--out FILE.json] [--screenshot FILE.png]
Without SRI24 under --data it serves the built-in kidney phantom. Exits 77 with a message
when Chromium, its driver or Selenium is missing.
"""
import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests",
                                "browser"))
from headless import chrome, served_url  # noqa: E402 (skips without Chromium or Selenium)
from selenium.webdriver.common.by import By  # noqa: E402

# Synthetic drag on the 3D view: mousedown, a mousemove every 16 ms for `ms`, mouseup.
DRAG_JS = """
const [ms, done] = arguments;
const stage = document.getElementById("stage");
const r = stage.getBoundingClientRect();
let x = r.left + r.width / 2, y = r.top + r.height / 2, t0 = performance.now(), k = 0;
const ev = (type, target) => target.dispatchEvent(new MouseEvent(type,
    { clientX: x, clientY: y, bubbles: true, cancelable: true, view: window }));
ev("mousedown", stage);
const timer = setInterval(() => {
  k++;
  x += 3; y += (k % 40 < 20 ? 1 : -1);
  ev("mousemove", window);
  if (performance.now() - t0 > ms) { clearInterval(timer); ev("mouseup", window); done(k); }
}, 16);
"""


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def med(rows, key):
    v = [r[key] for r in rows]
    return round(statistics.median(v), 1) if v else None


def summary(rows):
    return {"frames": len(rows), "paint_ms": med(rows, "paint"),
            "received_ms": med(rows, "received"), "render_ms": med(rows, "render"),
            "encode_ms": med(rows, "encode"),
            "kib": round(statistics.median(r["bytes"] for r in rows) / 1024, 1) if rows else None,
            "format": rows[-1]["type"] if rows else None,
            "kernel": rows[-1]["kernel"] if rows else None}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--voxfuse", required=True)
    ap.add_argument("--data", default=os.path.join(os.path.dirname(__file__), "../../shared/data"))
    ap.add_argument("--seconds", type=float, default=6)
    ap.add_argument("--modes", default="PF-OPP,MF-MPP")
    ap.add_argument("--out")
    ap.add_argument("--screenshot", help="a PNG of the page at the first view, first mode")
    args = ap.parse_args()
    sri = os.path.join(args.data, "sri24")
    channels = [os.path.join(sri, c + ".nii.gz") for c in ("spgr", "erly", "late")]
    case = "sri24" if all(os.path.exists(c) for c in channels) else "phantom"
    work = tempfile.mkdtemp(prefix="voxfuse-bench-viewer.")
    cmd = [os.path.abspath(args.voxfuse), "-q", "serve"] + \
        (channels if case == "sri24" else ["--work", work]) + ["--port", "0"]
    server = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    driver = None
    try:
        url = served_url(server, 120)
        if not url:
            raise RuntimeError("the server printed no URL: " + server.stderr.read())
        driver = chrome(600)
        driver.get(url)

        def state():
            return driver.execute_script("return window.voxfuse")

        def wait_full(after, limit=600):
            t = time.time()
            while time.time() - t < limit:
                s = state()
                if s and s["fullFrames"] > after and not driver.execute_script(
                        "return inflight || pending"):
                    return s
                time.sleep(0.1)
            raise RuntimeError("no full frame within %d s" % limit)

        wait_full(0)  # the first frame builds the programs
        methods = [o.get_attribute("value") for o in
                   driver.find_element(By.ID, "mode").find_elements(By.TAG_NAME, "option")]
        result = {"bench": "viewer", "case": case, "cpu": cpu_model(),
                  "load_average": [round(x, 2) for x in os.getloadavg()],
                  "chromium": driver.capabilities.get("browserVersion"), "modes": []}
        for mode in args.modes.split(","):
            if mode not in methods:
                print("bench_viewer: mode %s is not offered for %s (offered: %s)" %
                      (mode, case, ", ".join(methods)), file=sys.stderr)
                continue
            driver.execute_script(
                "const m = document.getElementById('mode'); m.value = arguments[0];"
                "m.dispatchEvent(new Event('change'));", mode)
            wait_full(state()["fullFrames"])
            # A short drag to build the preview programs, then the measured one.
            driver.execute_async_script(DRAG_JS, 800)
            wait_full(state()["fullFrames"])
            start = len(state()["log"])
            moves = driver.execute_async_script(DRAG_JS, args.seconds * 1000)
            s = wait_full(state()["fullFrames"])
            dragged = s["log"][start:]
            for view in ("anterior", "posterior", "left", "right", "superior", "inferior"):
                n = state()["fullFrames"]
                driver.find_element(By.CSS_SELECTOR, "button[data-view=%s]" % view).click()
                wait_full(n)
            rows = state()["log"][start:]
            if args.screenshot and not result["modes"]:
                n = state()["fullFrames"]
                driver.find_element(By.ID, "reset").click()
                wait_full(n)
                time.sleep(1)  # the slices and the readout
                driver.save_screenshot(args.screenshot)
            previews = [r for r in dragged if r["preview"] > 1]
            decision = driver.execute_script("return document.getElementById('decision').value")
            entry = {"mode": mode, "decision": decision, "drag_s": args.seconds, "mouse_moves": moves,
                     "previews": {}, "full": summary([r for r in rows[len(dragged):]
                                                      if r["preview"] == 1])}
            for f in sorted({r["preview"] for r in previews}):
                entry["previews"]["1/%d" % f] = summary([r for r in previews if r["preview"] == f])
            entry["previews"]["all"] = summary(previews)
            if previews:
                entry["previews_per_s"] = round(len(previews) / args.seconds, 1)
            result["modes"].append(entry)
        text = json.dumps(result, indent=2)
        print(text)
        if args.out:
            with open(args.out, "w") as f:
                f.write(text + "\n")
    finally:
        if driver:
            driver.quit()
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
