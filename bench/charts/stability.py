#!/usr/bin/python3
"""Stability: mean Dice against added noise and bias (SRI24, T1 and T1+PD+T2) and against
the kidney phantom's tissue contrast, for k-means, the plain and the weighted mixture. A
marker shows where each curve first drops more than 0.05 below its clean value."""
import common

results, out = common.args("stability")
doc = common.load(results, "stability")
b = doc["bench"]
fig, axes = common.plt.subplots(1, 3, figsize=(16, 5))
colours = {"kmeans": "tab:gray", "plain": "tab:orange", "prior": "tab:blue"}
names = {"kmeans": "k-means (voxfuse's, em::kmeans_labels)", "plain": "plain mixture",
         "prior": "weighted mixture (prior s=0.5, 26-nb)"}


def curves(ax, rows, key, sets, drop_below=True):
    for set_name, ls in sets:
        for m in ("kmeans", "plain", "prior"):
            rs = sorted([r for r in rows if r["method"] == m and r["channels"] == set_name],
                        key=lambda r: r[key], reverse=not drop_below)
            if not rs:
                continue
            x = [r[key] for r in rs]
            y = [r["mean_dice"] for r in rs]
            ax.plot(x, y, ls=ls, marker="o", ms=3, color=colours[m],
                    label="%s, %s" % (names[m], set_name))
            for xi, yi in zip(x, y):
                if yi < y[0] - 0.05:
                    ax.plot(xi, yi, marker="v", ms=9, color=colours[m], mfc="none")
                    break


sets = [("T1", "--"), ("T1+PD+T2", "-")]
curves(axes[0], b["noise"], "noise_pct", sets)
axes[0].set_xlabel("added noise (sd, % of each channel's in-mask 99th percentile)")
axes[0].set_title("SRI24: noise (bias 0)")
# Bias 0 is the clean study: the noise-0 rows.
bias_rows = b["bias"] + [dict(r, bias_pct=0) for r in b["noise"] if r["noise_pct"] == 0]
curves(axes[1], bias_rows, "bias_pct", sets)
axes[1].set_xlabel("bias field amplitude (%)")
axes[1].set_title("SRI24: bias field (noise 0)")
curves(axes[2], b["contrast"], "contrast", [("unenhanced+nephrographic+excretory", "-")],
       drop_below=False)
axes[2].invert_xaxis()
axes[2].set_xlabel("tissue contrast (x the phantom's HU differences; noise 12 HU)")
axes[2].set_title("kidney phantom, K = 5, 4 tissues scored")
for ax in axes:
    ax.set_ylabel("mean Dice")
    ax.grid(True, alpha=0.3)
axes[0].legend(fontsize=6.5, loc="lower left")
axes[2].legend(fontsize=6.5, loc="lower left")
common.footnote(fig, doc)
fig.tight_layout(rect=(0, 0.03, 1, 1))
common.save(fig, out)
