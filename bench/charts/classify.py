#!/usr/bin/python3
"""Classification front: mean Dice over CSF/GM/WM on SRI24 (T1+PD+T2) against seconds per
fit, every case of bench_classify front, the Pareto front marked, scikit-learn as points."""
import common

results, out = common.args("classify")
doc = common.load(results, "classify")
b = doc["bench"]
cases = b["front"]
fig, ax = common.plt.subplots(figsize=(10.5, 5.6))
styles = {"plain": ("tab:gray", "s"), "prior-26": ("tab:blue", "o"), "prior-6": ("tab:cyan", "o"),
          "paper": ("tab:purple", "v"), "potts": ("tab:pink", "^"),
          "iterations-prior": ("tab:green", "D"), "iterations-plain": ("olive", "d"),
          "storage": ("tab:orange", "P"), "init": ("tab:brown", "X")}
pts = [(c["seconds"]["min"], c["dice"]["mean"]) for c in cases]
seen = set()
for c, (t, d) in zip(cases, pts):
    col, mk = styles.get(c["group"], ("k", "."))
    ax.scatter(t, d, color=col, marker=mk, s=40,
               label=None if c["group"] in seen else c["group"], zorder=3)
    seen.add(c["group"])
front = common.pareto(pts)
ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=1, zorder=2,
        label="Pareto front")
for n, i in enumerate(front):
    ax.annotate(cases[i]["label"], pts[i], fontsize=7, xytext=(4, -10 - 9 * (n % 2)),
                textcoords="offset points")
for key, mk in (("sklearn_diag", "*"), ("sklearn_full", "*")):
    sk = b.get(key)
    if not sk:
        continue
    for cfg in sk["configs"]:
        d = cfg["dice"]["order"]
        mean = (d["CSF"] + d["GM"] + d["WM"]) / 3
        ax.scatter(cfg["fit_time_s"], mean, color="red", marker=mk, s=120, zorder=4)
        ax.annotate("scikit-learn GMM (%s cov.), %.1f s" % (sk["settings"]["covariance_type"],
                                                            cfg["fit_time_s"]),
                    (cfg["fit_time_s"], mean), fontsize=8, xytext=(-8, 6),
                    textcoords="offset points", ha="right", color="red")
ax.set_xscale("log")
ax.set_xlabel("seconds per fit (initialisation + EM + results; best of %d runs)"
              % cases[0]["seconds"]["n"])
ax.set_ylabel("mean Dice (CSF, GM, WM)")
ax.set_title("SRI24 T1+PD+T2, K = 3: Dice against time per fit")
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
common.footnote(fig, doc)
fig.tight_layout(rect=(0, 0.03, 1, 1))
common.save(fig, out)
