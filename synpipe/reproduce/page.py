"""The reproduction page: the verdict rows of :func:`synpipe.reproduce.judge.judge` as HTML.

Pure: a DataFrame in, the page's text out (the caller writes it); the styles are those of the
run report (``synpipe/report/templates/index.html.j2``).
"""

from __future__ import annotations

from collections.abc import Mapping
from html import escape

import pandas as pd

__all__ = ["render_page"]

_STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:1180px;margin:2em auto;padding:0 1em;
  color:#222;line-height:1.45}
h1{margin-bottom:0.2em}h2{margin-top:2em;border-bottom:1px solid #ddd;padding-bottom:0.2em}
a{color:#1a55a6}.note{color:#555;font-size:0.9em}
table{border-collapse:collapse;font-size:0.85em}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f2f2f2;font-weight:600}td.n{text-align:right;white-space:nowrap}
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
