#!/usr/bin/python3
"""Rendering front: image error (RMSE, SSIM) against a step-0.05-voxel reference against
ms per frame, for bench_render --front's variants; VTK against its own 0.05 mm reference."""
import common

results, out = common.args("render")
doc = common.load(results, "render")
cases = doc["bench"]["front"]
vtk = doc.get("vtk")
fig, axes = common.plt.subplots(1, 3, figsize=(15, 5.2))
kinds = {"default": "o", "step": "s", "termination": "^", "scale": "D", "skip": "x"}

t1 = [c for c in cases if c["scene"] == "sri24-t1"]
for ax, key, better in ((axes[0], "rmse", "lower"), (axes[1], "ssim", "higher")):
    for c in t1:
        ax.scatter(c["ms"]["min"], c[key], marker=kinds[c["kind"]], color="tab:blue", s=40,
                   zorder=3)
        ax.annotate(c["label"], (c["ms"]["min"], c[key]), fontsize=7, xytext=(4, 3),
                    textcoords="offset points")
    sign = -1 if key == "rmse" else 1
    pts = [(c["ms"]["min"], sign * c[key]) for c in t1]
    fr = common.pareto(pts)
    ax.plot([t1[i]["ms"]["min"] for i in fr], [t1[i][key] for i in fr], "b--", lw=1,
            label="voxfuse Pareto front")
    if vtk:
        v = vtk["front"]
        ax.plot([r["ms"]["min"] for r in v], [r[key] for r in v], "r*-", ms=10, lw=0.8,
                label="VTK fixed-point ray caster (vs its own 0.05 mm render)")
        for r in v:
            ax.annotate("VTK %g mm" % r["sample_distance_mm"], (r["ms"]["min"], r[key]),
                        fontsize=7, color="red", xytext=(4, -10), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("ms per frame (%d², best of the turned views)" % t1[0]["size"][0])
    ax.set_ylabel("%s against the reference (%s is better)" % (key.upper(), better))
    ax.set_title("SRI24 T1, PF-OPP (the VTK scene)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)

ax = axes[2]
methods = []
for c in cases:
    if c["scene"] == "sri24-t1":
        continue  # left panels (another image size)
    m = (c["scene"], c["fusion"])
    if m not in methods:
        methods.append(m)
cmap = common.plt.get_cmap("tab20")
for mi, m in enumerate(methods):
    cs = [c for c in cases if (c["scene"], c["fusion"]) == m]
    col = cmap(mi % 20)
    for c in cs:
        ax.scatter(c["ms"]["min"], max(1 - c["ssim"], 1e-5), marker=kinds[c["kind"]],
                   color=col, s=30)
    cs = sorted(cs, key=lambda c: c["ms"]["min"])
    ax.plot([], [], color=col, marker="o", ls="", label="%s %s" % m)
for k, mk in kinds.items():
    ax.scatter([], [], marker=mk, color="k", label=k)
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("ms per frame (%d², best of the turned views)" % cases[-1]["size"][0])
ax.set_ylabel("1 - SSIM against the step-0.05 reference")
ax.set_title("every fusion method (variants as markers)")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=6, ncol=2, loc="upper right")
common.footnote(fig, doc)
fig.tight_layout(rect=(0, 0.03, 1, 1))
common.save(fig, out)
