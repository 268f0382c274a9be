"""Kinematic synergy primitives (``kind: vmp``, seed 002) end to end on the small demo corpus.

fit -> evaluate -> generate -> report through the CLI on a private config holding only the
grasps dataset and one vmp model, then the ``generate --primitive`` mode of the CLI.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.core.vmp import VMP, trajectory_band
from synpipe.engine.store import Store
from synpipe.errors import StageError
from synpipe.io.registry import read_any
from synpipe.io.store import read_recordings
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.models.vmp import primitive_trajectory, write_trajectory
from synpipe.recording import Recording, Units

REPO = Path(__file__).resolve().parents[1]
NAME = "vmp_test"
TYPES = ["large_diameter", "lateral_pinch", "power_sphere", "tripod"]  # the small corpus's grasp types


def invoke(ws: Path, *args: str):
    return CliRunner().invoke(app, [*args, "-C", str(ws)])


def run_vmp(root: Path, corpus: Path) -> Path:
    """The grasps dataset and one vmp model, run through the CLI in a fresh workspace ``root``."""
    shutil.copytree(corpus, root / "data" / "raw" / "demo")
    cfg = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    cfg["name"] = NAME
    cfg["datasets"] = {"grasps": {"raw": cfg["datasets"]["grasps"]["raw"],
                                  "models": {"vmp": {"kind": "vmp", "n_synergies": 6, "generate": {}}}}}
    (root / "vmp.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    r = invoke(root, "run", "-c", str(root / "vmp.yaml"))
    assert r.exit_code == 0, r.output
    return root


@pytest.fixture(scope="module")
def ws(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> Path:
    return run_vmp(tmp_path_factory.mktemp("vmp_ws"), small_demo_corpus)


def entry(ws: Path, instance: str) -> Path:
    lock = yaml.safe_load((ws / "data/processed/locks" / f"{NAME}.lock.yaml").read_text())
    return Store(ws / "data/processed").entry_path(lock["stages"][instance]["key"])


@pytest.fixture(scope="module")
def export(ws: Path) -> dict:
    return json.loads((ws / "reports" / NAME / "models" / "grasps.vmp.json").read_text())


@pytest.fixture(scope="module")
def metrics(ws: Path) -> pd.DataFrame:
    df = pd.read_parquet(ws / "reports" / NAME / "metrics.parquet")
    return df[(df.dataset == "grasps") & (df.model == "vmp")]


def value(df: pd.DataFrame, split: str, metric: str, **quals: object) -> float:
    """The one value of ``metric`` with exactly these qualifiers (the others empty)."""
    sel = df[(df.split == split) & (df.metric == metric)]
    for col in ("method", "condition", "task", "n_kernels"):
        sel = sel[sel[col] == quals[col]] if col in quals else sel[sel[col].isna()]
    assert len(sel) == 1, (split, metric, quals)
    return float(sel.value.iloc[0])


def decode(export: dict, s: np.ndarray) -> np.ndarray:
    E = np.asarray(export["components"])
    return np.asarray(export["mean"]) + np.asarray(export["scale"]) * (np.asarray(s) @ E)


# ------------------------------------------------------------------------------------ fit


def test_export_has_a_primitive_per_grasp_type(export: dict) -> None:
    assert export["format"] == "synpipe-synergy-primitives/1" and export["kind"] == "vmp"
    assert export["joint_names"] == list(CYBERGLOVE_SENSORS) and export["units"] == "rad"
    k = export["n_synergies"]
    E = np.asarray(export["components"])
    assert k == 6 and E.shape == (6, 22) and np.allclose(E @ E.T, np.eye(6), atol=1e-10)
    assert len(export["mean"]) == len(export["scale"]) == 22
    assert 0 < export["cumulative_explained_variance"] <= 1
    assert sorted(export["primitives"]) == TYPES
    for gtype, p in export["primitives"].items():
        K = p["n_kernels"]
        assert K == 20 and len(p["centers"]) == len(p["widths"]) == K
        assert np.asarray(p["weight_mean"]).shape == (K, k)
        cov = np.asarray(p["weight_cov"])
        assert cov.shape == (K * k, K * k) and np.allclose(cov, cov.T)
        assert np.linalg.eigvalsh(cov).min() > -1e-9
        assert p["n_demos"] == len(p["demonstrations"]) >= 2 and p["sampling"]
        assert all(gtype in d for d in p["demonstrations"])
        assert p["goal_from_object_size"] is not None and len(p["goal_from_object_size"]["slope"]) == k
        vmp = VMP.from_json(p)  # the export rebuilds the primitive
        assert np.allclose(vmp.at([0.0])[0], p["start_mean"])
        assert np.allclose(vmp.at([1.0])[0], p["goal_mean"])


# ------------------------------------------------------------------------------------ evaluate


def test_metrics_rows_and_via_points(metrics: pd.DataFrame) -> None:
    vmp = [("pca_error_pct", {})] + [(m, {"method": "vmp", "condition": c})
                                     for m in ("primitive_error_pct", "combined_error_pct")
                                     for c in ("start_goal", "via3")]
    for split in ("train", "val", "test"):
        for name, quals in vmp:
            for t in (None, *TYPES):
                v = value(metrics, split, name, **quals, **({"task": t} if t else {}))
                assert np.isfinite(v) and 0 < v < 50
    # via-points from the demonstration bring the primitive closer to it (seed 002: 7.0 -> 3.9 %);
    # on the demo corpus this holds for the primitive alone on every type and for the combined error
    def test(name: str, method: str = "vmp", **quals: object) -> float:
        return value(metrics, "test", name, method=method, **quals)

    assert test("primitive_error_pct", condition="via3") < test("primitive_error_pct", condition="start_goal")
    assert test("combined_error_pct", condition="via3") < test("combined_error_pct", condition="start_goal")
    for t in TYPES:
        assert (test("primitive_error_pct", condition="via3", task=t)
                < test("primitive_error_pct", condition="start_goal", task=t))
    # headline: the combined error with three via-points, at the model's synergies
    assert value(metrics, "test", "error_pct") == pytest.approx(test("combined_error_pct", condition="via3"))
    # the kernel sweep 1..40: few kernels are worse than the configured 20, beyond 20 it is flat
    sweep = [value(metrics, "train", "kernel_sweep_error_pct", method="vmp", condition="start_goal",
                   n_kernels=K) for K in range(1, 41)]
    assert sweep[0] > sweep[19] and abs(sweep[39] - sweep[19]) < 0.1 * sweep[19]
    assert sweep[19] == pytest.approx(value(metrics, "train", "primitive_error_pct", method="vmp",
                                            condition="start_goal"), rel=1e-9)
    # wall-clock fit times are no metrics (a re-run would write another file)
    assert not metrics.metric.str.contains("time").any()
    assert set(metrics.units) == {"%", "1", "count", "rad", "rad²"}
    from synpipe.core.primitive_peers import peers_available

    if peers_available():
        for name, method, cond in (("primitive_error_pct", "promp", "start_goal"),
                                   ("primitive_error_pct", "promp", "via3"),
                                   ("primitive_error_pct", "dmp", "start_goal"),
                                   ("combined_error_pct", "promp", "via3"),
                                   ("combined_error_pct", "dmp", "start_goal")):
            assert np.isfinite(test(name, method, condition=cond))
        # a DMP has no via-points
        assert not ((metrics.method == "dmp") & (metrics.condition == "via3")).any()


def test_a_rerun_writes_the_same_metrics_byte_for_byte(ws: Path, tmp_path: Path,
                                                       small_demo_corpus: Path) -> None:
    """The same pipeline in a fresh workspace (empty cache) writes an identical metrics.parquet: no
    wall-clock time in it (the primitives' fit times were, issue 17), its glossary included."""
    again = run_vmp(tmp_path, small_demo_corpus)
    first, second = (w / "reports" / NAME / "metrics.parquet" for w in (ws, again))
    assert first.read_bytes() == second.read_bytes()


def test_report_tables(metrics: pd.DataFrame) -> None:
    from synpipe.report.primitive_figures import primitive_tables
    from synpipe.report.tables import headline_table

    head = headline_table(metrics)
    assert len(head) == 1 and np.isfinite(head.test_error_pct.iloc[0])
    tables = primitive_tables(metrics, "grasps", "vmp")
    err = tables["errors"]
    assert list(err.grasp_type) == [*TYPES, "all", "seed 002 (its own data)"]
    assert np.isfinite(err.iloc[:-1, 3:].to_numpy(dtype=float)).all()
    peers = tables["peers"]
    assert peers.primitive.iloc[0] == "VMP" and peers.start_goal_pct.iloc[0] == pytest.approx(
        value(metrics, "test", "primitive_error_pct", method="vmp", condition="start_goal"))


def test_trajectory_band_matches_samples() -> None:
    rng = np.random.default_rng(0)
    p = np.linspace(0.0, 1.0, 60)
    demos = [np.column_stack([np.tanh(8 * (p - 0.5 + rng.normal(0, 0.05))) + rng.normal(0, 0.1),
                              np.sin(3 * p) * rng.uniform(0.5, 1.5)]) for _ in range(12)]
    vmp = VMP(n_kernels=8).fit(demos)
    mean, sd = trajectory_band(vmp, p)
    ys = np.stack([vmp.at(p, w=w) for w in vmp.sample(4000, seed=1)])
    assert np.allclose(mean, vmp.at(p)) and np.allclose(sd[[0, -1]], 0.0, atol=1e-9)
    assert np.allclose(ys.std(axis=0), sd, atol=0.05 * sd.max())


# ------------------------------------------------------------------------------------ generate


def test_generated_recordings(ws: Path, export: dict) -> None:
    out = entry(ws, "generate:grasps/vmp")
    recs = {r.id: r for r in read_recordings(out / "generated.h5")}
    summary = json.loads((out / "generate.json").read_text())
    assert summary["kind"] == "vmp" and summary["n_generated"] == len(recs)
    assert summary["n_with_demonstration"] > 0 and 0 < summary["error_pct_mean"] < 20
    lo = np.array([-np.inf if v is None else v for v in export["limits"]["lo"]])
    hi = np.array([np.inf if v is None else v for v in export["limits"]["hi"]])
    for r in recs.values():
        assert r.joint_names == CYBERGLOVE_SENSORS and r.units.value == "rad"
        assert np.all(np.isfinite(r.values))
        assert np.all(r.values >= lo - 1e-12) and np.all(r.values <= hi + 1e-12)
        assert np.all(np.diff(r.time) > 0)
    kinds = {r.meta["generated"] for r in recs.values()}
    assert kinds == {"vmp_mean", "vmp_tau", "vmp_sample", "vmp_goal_object_size", "vmp_open_first",
                     "vmp_thumb_first", "vmp_fingers_first", "vmp_regrasp", "vmp_start_goal",
                     "vmp_goal_most_closed"}
    thumb = np.array(["thumb" in n.lower() for n in CYBERGLOVE_SENSORS])
    for t in TYPES:
        p = export["primitives"][t]
        kinds_t = [r.meta["generated"] for r in recs.values() if r.meta["primitive"] == t]
        assert kinds_t.count("vmp_sample") == 3
        mean, fast = recs[f"{t}_mean"], recs[f"{t}_tau2"]
        assert mean.time[-1] == pytest.approx(p["duration"])
        assert fast.time[-1] == pytest.approx(p["duration"] / 2)
        # open first: from a flexed start the hand opens (fingers extend) before it closes on the object
        flex = np.array([n.endswith(("MPJ", "PIJ", "DIJ")) and not n.startswith("Thumb")
                         for n in CYBERGLOVE_SENSORS])
        q = recs[f"{t}_open_first"].values[:, flex].mean(axis=1)
        i65 = int(round(0.65 * (len(q) - 1)))
        assert q[i65] < q[0] and q[i65] < q[-1]
        # thumb first / fingers first: halfway, the one named has gone further from start to goal
        for kind, first in (("thumb_first", thumb), ("fingers_first", ~thumb)):
            g = recs[f"{t}_{kind}"].values
            d = g[-1] - g[0]
            moving = np.abs(d) > 0.05
            frac = (g[len(g) // 2] - g[0]) / np.where(moving, d, 1.0)
            assert np.median(frac[first & moving]) > np.median(frac[~first & moving]) + 0.1, (t, kind)
        # the most closed posture seen for the type, as the goal
        closed = recs[f"{t}_goal_most_closed"].values[-1]
        np.testing.assert_allclose(closed, np.clip(decode(export, np.asarray(p["goal_most_closed"])),
                                                   lo, hi), atol=1e-9)
    ex = np.load(out / "example.npz")
    assert ex["recorded"].shape == ex["reconstructed"].shape and ex["recorded"].shape[1] == 22
    assert ex["adapt_y"].shape[0] == len(ex["adapt_labels"]) >= 5


# ------------------------------------------------------------------------------------ the CLI


def cli_primitive(ws: Path, *args: str):
    return invoke(ws, "generate", "-c", str(ws / "vmp.yaml"), "--primitive", "tripod", *args)


def test_cli_writes_a_trajectory(ws: Path, export: dict) -> None:
    p = export["primitives"]["tripod"]
    vmp = VMP.from_json(p)
    goal = np.asarray(p["goal_mean"]) + np.r_[0.1, np.zeros(5)]
    via = vmp.at([0.5])[0] + np.r_[-0.1, 0.05, np.zeros(4)]
    fmt = lambda v: ",".join(f"{x:.6f}" for x in v)  # noqa: E731
    r = cli_primitive(ws, "--goal", fmt(goal), "--via", f"0.5:{fmt(via)}", "--tau", "2",
                      "--out", str(ws / "x.csv"))
    assert r.exit_code == 0, r.output
    assert r.stdout.strip().startswith(f"wrote {ws / 'x.csv'}") and len(r.stdout.strip().splitlines()) == 1
    r1 = cli_primitive(ws, "--goal", fmt(goal), "--via", f"0.5:{fmt(via)}", "--out", str(ws / "y.h5"))
    assert r1.exit_code == 0, r1.output
    assert "synpipe angles CSV" in r.stdout
    assert (ws / "x.csv").read_text().startswith("# synpipe-angles 1\n# units: rad\n")
    (fast,) = read_any(ws / "x.csv")  # the CSV comes back through synpipe's readers, as angles
    (slow,) = read_recordings(ws / "y.h5")
    assert fast.meta["source_format"] == "angles_csv" and fast.units is Units.RAD
    assert fast.n_joints == 22 and list(fast.joint_names) == export["joint_names"]
    assert fast.meta["task"] == "tripod" and fast.meta["tau"] == 2.0 and fast.meta["via_progress"] == [0.5]
    assert fast.time[-1] == pytest.approx(p["duration"] / 2) and slow.time[-1] == pytest.approx(p["duration"])
    assert fast.time[-1] == pytest.approx(slow.time[-1] / 2)  # tau = 2 halves the duration
    prog = fast.time / fast.time[-1]
    at_via = np.array([np.interp(0.5, prog, fast.values[:, j]) for j in range(22)])
    assert np.allclose(at_via, decode(export, np.round(via, 6)), atol=2e-3)  # it passes the via-point
    assert np.allclose(fast.values[-1], decode(export, np.round(goal, 6)), atol=1e-9)
    # the default output: generated/TYPE.angles.csv in the workspace, not in the report folder
    # (which is replaced when the report is republished)
    r2 = cli_primitive(ws, "--tau", "1.5")
    assert r2.exit_code == 0, r2.output
    (default,) = read_any(ws / "generated" / "tripod.angles.csv")
    assert default.id == "tripod" and default.units is Units.RAD and default.n_joints == 22
    assert not (ws / "reports" / NAME / "generated").exists()


@pytest.mark.parametrize(("args", "match"), [
    (["--primitive", "no_such_grasp"], "--primitive: expected one of large_diameter, lateral_pinch, "
                                       "power_sphere, tripod, got 'no_such_grasp'"),
    (["--via", "0.5"], "--via: expected PHASE:v1,v2,..."),
    (["--via", "half:1,2,3,4,5,6"], "--via: expected a number for the phase"),
    (["--via", "1.5:1,2,3,4,5,6"], r"--via: expected a phase in \[0, 1\]"),
    (["--goal", "1,2,3"], "--goal: expected 6 synergy values, got 3"),
    (["--goal", "1,x"], "--goal: expected comma-separated numbers"),
    (["--joints", "--goal", "1,2,3,4,5,6"], r"--goal: expected 22 joint angles \(rad, --joints\), got 6"),
    (["--tau", "-1"], "--tau: expected a number > 0"),
    (["--out", "trajectory.txt"], "--out: expected a .csv or .h5 file"),
    (["--model", "no_such_model.json"], "--model: expected an exported primitive JSON file"),
    (["--start", "0,0,0,0,0,0", "--via", "0:1,0,0,0,0,0"],
     "--via: expected no via-point at phase 0 beside --start"),
    (["--force", "fit"], "--force: expected no stage options with --primitive"),
])
def test_cli_primitive_errors(ws: Path, args: list[str], match: str) -> None:
    r = cli_primitive(ws, *args)
    assert r.exit_code == 1, r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    import re

    assert re.search(match, lines[0]), lines[0]
    assert "Traceback" not in r.output


def test_primitive_trajectory_in_joint_space(export: dict, tmp_path: Path) -> None:
    p = export["primitives"]["power_sphere"]
    q_goal = decode(export, np.asarray(p["goal_mean"]) * 0.9)  # a posture inside the synergy space
    rec = primitive_trajectory(export, "power_sphere", goal=q_goal.tolist(), joint_space=True, n_steps=50)
    assert rec.n_frames == 50 and np.allclose(rec.values[-1], q_goal, atol=1e-9)
    with pytest.raises(StageError, match="--via 0.3: expected 22 joint angles"):
        primitive_trajectory(export, "power_sphere", via=[(0.3, [0.0] * 6)], joint_space=True)
    with pytest.raises(StageError, match="--via: expected via-points at distinct phases"):
        primitive_trajectory(export, "power_sphere", via=[(0.3, [0.0] * 6), (0.3, [0.1] * 6)])
    odd = Recording(id="x", joint_names=("a", "b"), time=np.arange(3.0), values=np.zeros((3, 2)))
    assert write_trajectory(tmp_path / "x.csv", odd).startswith("synpipe angles CSV")  # any joint names
    (back,) = read_any(tmp_path / "x.csv")
    assert back.joint_names == ("a", "b") and back.units is Units.RAD and back.n_frames == 3
    write_trajectory(tmp_path / "x.h5", odd)
    assert read_recordings(tmp_path / "x.h5")[0].n_frames == 3
    assert not list(tmp_path.glob(".*.tmp"))  # written through a temporary file, renamed into place


def test_primitive_options_need_primitive_and_a_complete_export(ws: Path, export: dict,
                                                                tmp_path: Path) -> None:
    r = invoke(ws, "generate", "--tau", "2")  # no --primitive: the option would be ignored
    assert r.exit_code == 1 and "error: --tau: expected --primitive TYPE with it, got none" in r.stderr
    broken = {k: v for k, v in export.items() if k != "primitives"}
    (tmp_path / "broken.json").write_text(json.dumps(broken))
    r = cli_primitive(ws, "--model", str(tmp_path / "broken.json"))
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert "error: --model: expected the keys" in r.stderr and "got no primitives" in r.stderr


def test_cli_goal_closed_is_the_most_closed_posture_seen(ws: Path, export: dict) -> None:
    out = ws / "closed.angles.csv"
    r = cli_primitive(ws, "--goal", "closed", "--out", str(out))
    assert r.exit_code == 0, r.output
    (rec,) = read_any(out)
    goal = decode(export, np.asarray(export["primitives"]["tripod"]["goal_most_closed"]))
    lo = np.array([-np.inf if v is None else v for v in export["limits"]["lo"]])
    hi = np.array([np.inf if v is None else v for v in export["limits"]["hi"]])
    np.testing.assert_allclose(rec.values[-1], np.clip(goal, lo, hi), atol=1e-9)
    r = cli_primitive(ws, "--goal", "open")
    assert r.exit_code == 1 and "error: --goal: expected comma-separated numbers" in r.stderr
