"""The reproduction page: the verdict rows of :func:`synpipe.reproduce.judge.judge` as HTML.

Pure: a DataFrame in, the page's text out (the caller writes it); the styles are the run report's
shared rules (``synpipe/report/templates/base.css``) and this page's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from html import escape
from importlib import resources

import pandas as pd

__all__ = ["render_page"]

_STYLE = (resources.files("synpipe.report") / "templates" / "base.css").read_text(encoding="utf-8") + """
th,td{text-align:left}td.n{text-align:right;white-space:nowrap}
.v-reproduced{color:#1e6b2e;font-weight:600}.v-same{color:#7a4f00;font-weight:600}
.v-not{color:#a50e0e;font-weight:600}.v-missing{color:#555}
"""
_CLASS = {"reproduced": "v-reproduced", "same direction": "v-same", "not reproduced": "v-not",
          "not produced": "v-missing"}
SEED_TITLES = {
    "000": "Kinematic Synergies in Human Bimanual Manipulation",
    "001": "Conditional Postural Synergies I: Representations",
    "002": "Kinematic Synergy Primitives for Human-Like Grasp Motion Generation",
    "003": "Experimental Evaluation of Synergy-Based In-Hand Manipulation",
    "004": "Human Cognition-Inspired Robotic Grasping",
}


def render_page(rows: pd.DataFrame, *, runs: Mapping[str, str]) -> str:
    """The HTML page of the verdict ``rows``; ``runs`` maps each config that ran to a line on how
    (corpus, overrides, duration), printed under its seed."""
    counts = rows["verdict"].value_counts()
    summary = ", ".join(f"{int(counts.get(v, 0))} {v}" for v in _CLASS)
    out = ["<!doctype html>", "<html lang=en><head><meta charset=utf-8>",
           "<title>synpipe: reproduction of the seeds</title>", f"<style>{_STYLE}</style></head><body>",
           "<h1>Reproduction of the seeds</h1>",
           f"<p>{len(rows)} quantities of the five seed documents (../shared/seeds): {escape(summary)}. "
           "Paper values are typed in from the seed texts (synpipe/reproduce/paper_values.yaml, with "
           "their sources); the tolerances are ours. Table: reproduction.parquet.</p>"]
    for seed, group in rows.groupby("seed", sort=True):
        out.append(f"<h2>Seed {escape(str(seed))}: {escape(SEED_TITLES.get(str(seed), ''))}</h2>")
        for cfg in dict.fromkeys(group["config"]):
            out.append(f"<p class=note>config <code>configs/{escape(str(cfg))}.yaml</code>: "
                       f"{escape(runs.get(str(cfg), 'not run'))}</p>")
        out.append("<table><tr><th>quantity</th><th>source</th><th>paper</th><th>ours</th>"
                   "<th>difference</th><th>unit</th><th>verdict</th><th>why</th></tr>")
        for r in group.itertuples(index=False):
            cls = _CLASS.get(str(r.verdict), "")
            out.append(f"<tr id=\"{escape(str(r.id))}\"><td>{escape(str(r.what))}</td>"
                       f"<td>{escape(str(r.source))}</td><td class=n>{escape(str(r.paper))}</td>"
                       f"<td class=n>{escape(str(r.ours))}</td><td class=n>{escape(str(r.difference))}</td>"
                       f"<td>{escape(str(r.unit))}</td><td class={cls}>{escape(str(r.verdict))}</td>"
                       f"<td>{escape(str(r.reason))}</td></tr>")
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
