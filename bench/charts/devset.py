#!/usr/bin/python3
"""Development set, Dice against seconds: voxfuse's start choices beside ANTs Atropos and
scikit-learn on the same voxels. Left, SRI24 T1+PD+T2 (mean Dice of CSF/GM/WM) clean and
degraded; right, the patients (Dice of the lesion / tumour class, K = 5 for the peers).
Reads bench/results/devset.json: {"suite": ..., "runs": [{"method": ..., "rows": [...]}]},
the rows of bench/devset.py (voxfuse) and bench/peers/devset_peers.py (peers)."""
import common

results, out = common.args("devset")
doc = common.load(results, "devset")
fig, (a, b) = common.plt.subplots(1, 2, figsize=(12, 5.2))
markers = "osD^vP*Xhp<>d8"
levels = {}
for n, run in enumerate(doc["runs"]):
    mk = markers[n % len(markers)]
    sri = [r for r in run["rows"] if r["case"] == "sri24" and r.get("channels") == "T1+PD+T2"
           and r.get("seed", 1) == 1 and r.get("mrf") in (None, 0.1)]
    for r in sri:
        key = "%g %% / %g %%" % (r["noise_pct"], r["bias_pct"])
        col = levels.setdefault(key, "C%d" % len(levels))
        a.scatter(r["seconds"], r["mean_dice"], color=col, marker=mk, s=55, zorder=3)
    pts = [r for r in run["rows"] if r["case"] != "sri24" and r["case"] != "phantom"
           and r.get("classes_asked", r.get("classes")) in (4, 5)]
    for r in pts:
        col = {"ms": "tab:red"}.get(r["case"][:2], "tab:purple" if "0005" in r["case"]
                                    else "tab:green")
        b.scatter(r["seconds"], r["dice"], color=col, marker=mk, s=55, zorder=3)
    a.scatter([], [], color="k", marker=mk, label=run["method"])
for key, col in levels.items():
    a.scatter([], [], color=col, marker="s", label="noise / bias " + key)
for lab, col in (("MS patient 26 (lesions)", "tab:red"), ("BRATS pat0005 (tumour)", "tab:purple"),
                 ("BRATS pat0006 (tumour)", "tab:green")):
    b.scatter([], [], color=col, marker="s", label=lab)
for ax, title, ylab in ((a, "SRI24 T1+PD+T2, K = 3", "mean Dice (CSF, GM, WM)"),
                        (b, "patients, K = 4 and 5", "Dice of the lesion / tumour class")):
    ax.set_xscale("log")
    ax.set_xlabel("seconds (voxfuse: the whole classify command; peers: the fit)")
    ax.set_ylabel(ylab)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
a.legend(fontsize=7, loc="center right")
b.legend(fontsize=7, loc="center right")
common.footnote(fig, doc, device=doc.get("machine"))
fig.tight_layout(rect=(0, 0.03, 1, 1))
common.save(fig, out)
