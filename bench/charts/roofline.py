#!/usr/bin/python3
"""Roofline: this machine's measured limits (triad GB/s, FMA GFLOP/s, bench_roofline) and
every kernel's achieved GB/s and GFLOP/s from its bench's traffic / flop model: the EM
E-step + statistics (bench_classify speed-sri24), the slice colouring (bench_slices) and the ray caster (bench_render --front,
render.json, when present)."""
import common

results, out = common.args("roofline")
doc = common.load(results, "roofline")
lim = doc["limits"]
bw, peak = lim["triad"]["GB_per_s"], lim["fma"]["GFLOP_per_s"]
pts = []  # (label, GB/s, GFLOP/s)
for case in doc["em"]["speed"]:
    for r in case["runs"]:
        pts.append(("EM %s (%s)" % (r["weighting"], case["study"]), r["GB_per_s"],
                    r["GFLOP_per_s"]))
if "slices" in doc:  # the slice-colouring kernel (bench_slices, whole render call)
    sl = doc["slices"]
    pts.append(("slices, %d properties (coarse model)" % sl["properties"], sl["GB_per_s"],
                sl["GFLOP_per_s"]))
render = common.load(results, "render", required=False)
if render:
    for c in render["bench"]["front"]:
        if c["kind"] == "default" and (c["scene"], c["fusion"]) in (
                ("sri24-t1", "PF-OPP"), ("sri24-3ch", "PF-OPP"), ("sri24-3ch", "CF-MPP"),
                ("phantom", "composed")):
            pts.append(("ray cast %s %s (coarse model)" % (c["scene"], c["fusion"]), c["GB_per_s"],
                        c["GFLOP_per_s"]))
fig, ax = common.plt.subplots(figsize=(8.5, 5.6))
xs = [10 ** (e / 20) for e in range(-40, 61)]
ax.plot(xs, [min(peak, bw * x) for x in xs], "k-", lw=2)
ax.annotate("triad %.1f GB/s" % bw, (xs[5], bw * xs[5]), fontsize=8, rotation=0,
            xytext=(0, 8), textcoords="offset points")
ax.annotate("FMA loop %.0f GFLOP/s" % peak, (xs[-20], peak), fontsize=8,
            xytext=(0, 5), textcoords="offset points")
markers = "osDv^P<>X"
for i, (label, gb, gf) in enumerate(pts):
    ai = gf / gb if gb > 0 else 0
    ax.scatter(ai, gf, marker=markers[i % len(markers)], s=60, zorder=3,
               label="%s: %.1f GB/s, %.1f GFLOP/s" % (label, gb, gf))
# Marching cubes does integer and table work: no flops to place it by, so its achieved
# bandwidth (resident extraction, bench_surfaces' traffic model) is drawn on the triad's
# roof at the left edge and listed in the legend.
for case in doc.get("surfaces", {}).get("cases", []):
    if case["name"] in ("phantom_cortex", "sphere_256"):
        gb = case["resident_GB_per_s"]
        ax.scatter(xs[0], bw * xs[0] * gb / bw, marker="x", s=60, zorder=3,
                   label="marching cubes %s: %.2f GB/s, no flops (at the roof's left edge, "
                   "scaled by GB/s)" % (case["name"], gb))
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("arithmetic intensity (flop per byte, from each bench's model)")
ax.set_ylabel("GFLOP/s")
ax.set_title("roofline of %s (PoCL)" % lim["device"])
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=7, loc="lower right")
common.footnote(fig, doc, device=lim["device"])
fig.tight_layout(rect=(0, 0.03, 1, 1))
common.save(fig, out)
