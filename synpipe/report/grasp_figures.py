"""The report's grasp simulation: ε per grasp type (seed 002, Fig. 4), success rates, the PI²
learning curve (seed 004, Fig. 7), and the tables beside them."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from synpipe.report.figures import save_figure, subplots, wrap

#: seed 002, IV-B: ε over all generated grasps on the simulated human hand, and over power grasps
SEED002_EPSILON = {"all": 0.13, "power": 0.18}
GRASP_COLUMNS = ["dataset", "model", "source", "recording", "grasp_type", "grasp_class", "object",
                 "object_scale", "hand", "epsilon", "success", "n_contacts", "max_penetration_mm", "moved_mm",
                 "turned_deg",
                 "touching", "verdict", "seconds", "step_share"]
LEARNING_COLUMNS = ["dataset", "hand", "object", "grasp_type", "update", "cost", "epsilon", "success",
                    "sample_success_rate", "theta", "theta_error"]


def grasp_summary_table(grasps: pd.DataFrame) -> pd.DataFrame:
    """Per dataset, hand and source: grasps, success rate, mean ε (all, power grasps), the share of
    grasps whose verdict is not ok, beside seed 002's ε."""
    rows = []
    for (ds, hand, src), g in grasps.groupby(["dataset", "hand", "source"], sort=True):
        power = g[g.grasp_class == "power"]
        rows.append({"dataset": ds, "hand": hand, "source": src, "grasps": len(g),
                     "success %": round(100 * float(g.success.mean()), 1),
                     "ε mean": round(float(g.epsilon.mean()), 4),
                     "ε power": round(float(power.epsilon.mean()), 4) if len(power) else None,
                     "ε > 0 %": round(100 * float((g.epsilon > 0).mean()), 1),
                     "not ok %": round(100 * float((g.verdict != "ok").mean()), 1),
                     "seed 002 ε (all / power)": f"{SEED002_EPSILON['all']} / {SEED002_EPSILON['power']}"})
    return pd.DataFrame(rows)


def learning_summary_table(learning: pd.DataFrame) -> pd.DataFrame:
    """Per dataset and held-out object: the network's grasp against network + PI² (last update)."""
    rows = []
    for (ds, hand, obj, gtype), g in learning.groupby(["dataset", "hand", "object", "grasp_type"], sort=True):
        g = g.sort_values("update")
        first, last = g.iloc[0], g.iloc[-1]
        rows.append({"dataset": ds, "hand": hand, "object": obj, "grasp_type": gtype,
                     "network ε": round(float(first.epsilon), 4), "network held": bool(first.success),
                     "updates": int(last["update"]), "PI² ε": round(float(last.epsilon), 4),
                     "PI² held": bool(last.success),
                     "samples held % (last update)": round(100 * float(last.sample_success_rate), 1)})
    return pd.DataFrame(rows)


def epsilon_figure(grasps: pd.DataFrame, dataset: str, path: Path, colors: Sequence[str], dpi: int) -> str:
    """ε per grasp type (mean and each grasp), one bar group per source, seed 002's values dashed."""
    g = grasps[grasps.dataset == dataset]
    types = sorted(g.grasp_type.unique())
    sources = sorted(g.source.unique())
    fig, ax = subplots(figsize=(max(5.0, 1.2 * len(types) + 2), 3.4))
    width = 0.8 / max(len(sources), 1)
    for k, src in enumerate(sources):
        s = g[g.source == src]
        means = [float(s[s.grasp_type == t].epsilon.mean()) if (s.grasp_type == t).any() else np.nan
                 for t in types]
        x = np.arange(len(types)) + (k - (len(sources) - 1) / 2) * width
        ax.bar(x, means, width=width * 0.9, color=colors[k % len(colors)], alpha=0.8,
               label=f"{src} ({100 * s.success.mean():.0f} % held)")
        for i, t in enumerate(types):
            e = s[s.grasp_type == t].epsilon.to_numpy()
            ax.scatter(np.full(len(e), x[i]), e, s=8, color="k", zorder=3, linewidths=0)
    ax.axhline(SEED002_EPSILON["all"], color="k", ls="--", lw=0.8)
    ax.axhline(SEED002_EPSILON["power"], color="k", ls=":", lw=0.8)
    ax.set_xticks(np.arange(len(types)), [t.replace("_", " ") for t in types], rotation=20, fontsize=8)
    ax.set_ylabel("ε (Ferrari–Canny, L1)")
    ax.legend(fontsize=7)
    hand = ", ".join(sorted(g.hand.unique()))
    cap = (f"{dataset}: ε of the final grasps per grasp type on the simulated {hand} hand (bars: mean, dots: "
           f"each grasp), by source, with the share of grasps that held the shake test; seed 002's "
           f"ε = {SEED002_EPSILON['all']} over all its generated grasps (dashed) and "
           f"{SEED002_EPSILON['power']} over power grasps (dotted), on the MMM human hand in Simox")
    ax.set_title(wrap(cap, max(5.0, 1.2 * len(types) + 2), 8), fontsize=8)
    save_figure(fig, path, dpi)
    return cap


def learning_figure(learning: pd.DataFrame, dataset: str, path: Path, colors: Sequence[str], dpi: int) -> str:
    """Seed 004, Fig. 7: ε and success of the PI² mean against the updates, per held-out object
    (update 0: the network alone), and the samples' success rate."""
    g = learning[learning.dataset == dataset]
    fig, (a1, a2) = subplots(1, 2, figsize=(8.0, 3.2))
    for k, ((obj, gtype), s) in enumerate(sorted(g.groupby(["object", "grasp_type"]))):
        s = s.sort_values("update")
        c = colors[k % len(colors)]
        a1.plot(s["update"], s.epsilon, "-o", color=c, ms=3, lw=1.2,
                label=f"{obj} ({gtype.replace('_', ' ')})")
        held = s[s.success]
        a1.scatter(held["update"], held.epsilon, s=40, facecolors="none", edgecolors=c)
        a2.plot(s["update"][1:], 100 * s.sample_success_rate[1:], "-o", color=c, ms=3, lw=1.2)
    a1.set(xlabel="PI² update (0: the network alone)", ylabel="ε of the mean θ")
    a2.set(xlabel="PI² update", ylabel="samples that held (%)", ylim=(-5, 105))
    a1.legend(fontsize=7)
    hand = ", ".join(sorted(g.hand.unique()))
    cap = (f"{dataset}: PI² in synergy space on the simulated {hand} hand (seed 004, Fig. 7): ε of the mean "
           f"coefficients after each update, circled where that grasp held the shake test (left), and the "
           f"share of the K sampled grasps that held (right); one line per held-out object")
    fig.suptitle(wrap(cap, 8.0, 8), fontsize=8)
    save_figure(fig, path, dpi)
    return cap
