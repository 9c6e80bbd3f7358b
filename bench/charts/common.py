"""Shared helpers of the suite's chart scripts (run with /usr/bin/python3: Debian's
matplotlib). Each script: `<part>.py RESULTS_DIR OUT.png`."""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def args(part):
    if len(sys.argv) != 3:
        raise SystemExit("usage: %s RESULTS_DIR OUT.png" % os.path.basename(sys.argv[0]))
    return sys.argv[1], sys.argv[2]


def load(results, part, required=True):
    """bench/results/<part>.json, or one clear line and exit 1 when it is missing."""
    path = os.path.join(results, part + ".json")
    if not os.path.exists(path):
        if not required:
            return None
        raise SystemExit("%s: %s is missing (run bench/run_suite.sh --only %s)"
                         % (os.path.basename(sys.argv[0]), path, part))
    try:
        with open(path) as f:
            return json.load(f)
    except ValueError as e:
        raise SystemExit("%s: %s is not JSON (%s)" % (os.path.basename(sys.argv[0]), path, e))


def pareto(points):
    """Indices of the points (cost, quality) that no other point beats: lower cost and at
    least the quality, or the cost and higher quality. Sorted by cost."""
    idx = sorted(range(len(points)), key=lambda i: (points[i][0], -points[i][1]))
    front, best = [], -float("inf")
    for i in idx:
        if points[i][1] > best:
            front.append(i)
            best = points[i][1]
    return front


def footnote(fig, doc, device=None):
    s = doc.get("suite", {})
    dev = device or doc.get("bench", {}).get("device", "?")
    load = ("; load average %.1f -> %.1f" % (s["load_average_before"], s["load_average_after"])
            if "load_average_before" in s else "")
    fig.text(0.01, 0.005,
             "%s, %s%s on %s CPUs%s" % (dev, s.get("date_utc", "?"), load, s.get("cpus", "?"),
                                         ", --quick" if s.get("quick") else ""),
             fontsize=7, color="0.35", ha="left", va="bottom")


def save(fig, out):
    tmp = out + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, out)
