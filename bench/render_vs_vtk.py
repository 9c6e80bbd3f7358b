#!/usr/bin/python3
"""Every fusion method against VTK in one run: rounds that alternate VTK's single-volume scene
(bench/peers/vtk_raycast.py) with bench_render's cases, so each ratio compares frames taken
minutes apart at most on this machine, whose speed drifts.

A round is: bench_render --only PART --reps R --main-only for each part (sri24-t1, sri24-3ch,
phantom), then VTK; the first round starts with one more VTK run. Each case's ratio in a
round is VTK's faster median of the runs just before and just after it (the comparison that
favours VTK) over the case's median ms per frame. The summary gives per case the median of
the rounds' medians and the smallest, median and largest ratio; the load average is recorded
before and after each round.

Usage: /usr/bin/python3 bench/render_vs_vtk.py [--bench-render build/bin/bench_render]
           [--rounds 3] [--reps 7] [--parts sri24-t1,sri24-3ch,phantom] [--record]
--record writes the run to bench/results/render_speed.json. Prints one JSON object
(progress and a table on stderr). Needs VTK under /usr/bin/python3 and xvfb-run
(bench/peers/README.md).
"""
import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PARTS = ("sri24-t1", "sri24-3ch", "phantom")


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def fail(msg):
    print("render_vs_vtk.py: error: " + msg, file=sys.stderr)
    sys.exit(1)


def load():
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
    except OSError:
        return platform.processor()
    name = next((ln.split(":", 1)[1].strip() for ln in info.splitlines()
                 if ln.startswith("model name")), platform.processor())
    avx512 = " avx512f" in info
    return "%d-core %s %s AVX-512" % (os.cpu_count(), name, "with" if avx512 else "without")


def run_json(cmd, what):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        fail("%s failed (exit %d): %s" % (what, r.returncode,
                                          (r.stderr.strip().splitlines() or ["no output"])[-1]))
    try:
        return json.loads(r.stdout)
    except json.JSONDecodeError:
        fail("%s printed no JSON" % what)


def vtk_ms(reps):
    cmd = ["xvfb-run", "-a", "/usr/bin/python3", os.path.join(HERE, "peers", "vtk_raycast.py"),
           "--reps", str(reps)]
    return run_json(cmd, "VTK (bench/peers/vtk_raycast.py)")["ms"]["median"]


def key(case):
    return "%s %s" % (case["name"], case["fusion"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bench-render", default=os.path.join(ROOT, "build", "bin", "bench_render"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--reps", type=int, default=7, help="frames per case and per VTK run")
    ap.add_argument("--parts", default=",".join(PARTS))
    ap.add_argument("--record", action="store_true",
                    help="write the run to bench/results/render_speed.json")
    a = ap.parse_args()
    if a.rounds < 1:
        fail("--rounds %d: at least one round" % a.rounds)
    if a.reps < 1:
        fail("--reps %d: at least one frame" % a.reps)
    parts = [p for p in a.parts.split(",") if p]
    bad = [p for p in parts if p not in PARTS]
    if bad or not parts:
        fail("--parts %s: each part is one of %s" % (a.parts, ", ".join(PARTS)))
    if not os.access(a.bench_render, os.X_OK):
        fail("%s: not an executable (build first, or --bench-render PATH)" % a.bench_render)
    if not shutil.which("xvfb-run"):
        fail("xvfb-run not found (apt-get install xvfb)")

    t0 = time.time()
    vtk_before = vtk_ms(a.reps)
    rounds, device = [], None
    for r in range(a.rounds):
        load0 = load()
        cases = []
        for part in parts:
            log("round %d/%d: bench_render --only %s" % (r + 1, a.rounds, part))
            doc = run_json([a.bench_render, "--only", part, "--reps", str(a.reps), "--main-only"],
                           "bench_render --only " + part)
            device = doc.get("device", device)
            cases += doc["cases"]
        vtk_after = vtk_ms(a.reps)
        vtk = min(vtk_before, vtk_after)
        rows = [{"case": key(c), "kernel": "16 rays" if c.get("packet", 1) > 1 else "1 ray",
                 "ms": c["ms"]["median"], "vtk_over_ms": round(vtk / c["ms"]["median"], 2)}
                for c in cases]
        rounds.append({"load_average_before_after": [load0, load()],
                       "vtk_ms_before_after": [vtk_before, vtk_after], "cases": rows})
        vtk_before = vtk_after

    summary = []
    for row in rounds[0]["cases"]:
        ms = [next(c for c in rd["cases"] if c["case"] == row["case"])["ms"] for rd in rounds]
        ratio = [next(c for c in rd["cases"] if c["case"] == row["case"])["vtk_over_ms"]
                 for rd in rounds]
        summary.append({"case": row["case"], "kernel": row["kernel"],
                        "ms_median": round(statistics.median(ms), 1),
                        "vtk_over_ms": {"min": min(ratio), "median": statistics.median(ratio),
                                        "max": max(ratio)}})
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                            capture_output=True, text=True).stdout.strip() or "unknown"
    out = {"bench": "render_speed", "machine": "%s (PoCL %s)" % (cpu_model(), device),
           "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "commit": commit,
           "seconds": round(time.time() - t0), "reps": a.reps,
           "bench_render_options": "--only PART --reps %d --main-only" % a.reps,
           "vtk": "bench/peers/vtk_raycast.py --reps %d under xvfb-run" % a.reps,
           "ratio": "VTK's faster median of the runs before and after / the case's median",
           "rounds": rounds, "summary": summary}
    text = json.dumps(out, indent=1)
    print(text)
    if a.record:
        path = os.path.join(HERE, "results", "render_speed.json")
        with open(path + ".tmp", "w") as f:
            f.write(text + "\n")
        os.replace(path + ".tmp", path)
        log("wrote " + path)
    # VTK's own time and the load per round first: a ratio that rises while VTK's time does
    # is VTK slowing down (its two threads suffer more from a busy host than PoCL's), not a
    # gain of ours.
    for i, rd in enumerate(rounds):
        log("round %d: VTK %.1f / %.1f ms before / after, load %.2f / %.2f" %
            ((i + 1,) + tuple(rd["vtk_ms_before_after"]) + tuple(rd["load_average_before_after"])))
    log("%-28s %-8s %9s  %s" % ("case", "kernel", "ms", "VTK / ms (min, median, max)"))
    for s in summary:
        v = s["vtk_over_ms"]
        log("%-28s %-8s %9.1f  %.2f %.2f %.2f" % (s["case"], s["kernel"], s["ms_median"],
                                                  v["min"], v["median"], v["max"]))


if __name__ == "__main__":
    main()
