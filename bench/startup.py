"""Start-up of the command line (issue 17): ``make bench`` -> reports/bench/startup.json and a table.

CPU seconds (user + system, ``resource.getrusage(RUSAGE_CHILDREN)``) of a fresh process for each of
``synpipe --version``, ``synpipe --help``, ``synpipe inspect FILE`` on the small real MVNX file of
``../shared`` (112 frames; a demo glove CSV without ``../shared``), the median of ``REPEATS`` runs
each. Beside them, in the same run and the same way, the
floor any Python command line pays: the bare interpreter (``python -c pass``), and the interpreter
importing numpy (which reading any recording needs). The issue's target: the first three within
0.5 s of CPU.
"""

from __future__ import annotations

import json
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

REPO = Path(__file__).resolve().parents[1]
SYNPIPE = Path(sys.executable).parent / "synpipe"
MVNX = REPO.parent / "shared" / "data" / "real" / "mvnx" / "blender-mvnx-io_test_mocap.mvnx"
REPEATS = 7


def cpu_seconds(cmd: list[str], cwd: Path) -> float:
    """The median CPU seconds of ``cmd`` run ``REPEATS`` times (its output discarded)."""
    got = []
    for _ in range(REPEATS):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        got.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return statistics.median(got)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        ws = Path(tmp)
        if MVNX.is_file():
            sample = MVNX
        else:  # one demo glove recording
            subprocess.run([str(SYNPIPE), "demo", "--out", str(ws / "demo")], check=True,
                           stdout=subprocess.DEVNULL)
            sample = sorted((ws / "demo" / "grasps").glob("*.csv"))[0]
        rows = {
            "python -c pass": [sys.executable, "-c", "pass"],
            "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
            "synpipe --version": [str(SYNPIPE), "--version"],
            "synpipe --help": [str(SYNPIPE), "--help"],
            f"synpipe inspect {sample.name}": [str(SYNPIPE), "inspect", str(sample)],
        }
        result = {name: cpu_seconds(cmd, ws) for name, cmd in rows.items()}
    floor = result["python -c pass"]
    out = REPO / "reports" / "bench" / "startup.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"repeats": REPEATS, "cpu_s": result,
                               "over_bare_python": {k: v / floor for k, v in result.items()},
                               "target_cpu_s": 0.5}, indent=2) + "\n")
    t = Table(title=f"start-up, CPU s (median of {REPEATS}); target of issue 17: 0.5 s")
    for c in ("command", "CPU s", "× bare python"):
        t.add_column(c)
    for name, v in result.items():
        t.add_row(name, f"{v:.3f}", f"{v / floor:.1f}")
    Console().print(t)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
