"""The whole pipeline on the small demo corpus, through the CLI, as `make demo` runs it.

Also the CI table check: the report's headline tables against ``tests/expected/``.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from expected_tables import (
    EXPECTED,
    TOLERANCES,
    compare,
    left_out,
    run_small_demo,
    tables_from_metrics,
    tables_from_report,
)
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.io.model_store import load_model

REPO = Path(__file__).resolve().parents[1]
CONFIG = str(REPO / "configs" / "demo.yaml")
WITHOUT = [a for d in left_out() for a in ("--without", d)]  # what `make demo` leaves out here


@pytest.fixture(scope="session")
def demo_ws(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ws = tmp_path_factory.mktemp("demo_ws")
    run_small_demo(ws)
    return ws


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


def test_demo_outputs_exist_and_parse(demo_ws: Path) -> None:
    rep = demo_ws / "reports" / "demo"
    html = (rep / "index.html").read_text()
    assert "<table>" in html and "Headline numbers" in html
    assert "<NA>" not in html and ">nan<" not in html  # an undefined number shows as a dash
    imgs = re.findall(r"<img ([^>]*)>", html)
    for img in imgs:
        png = rep / re.search(r'src="([^"]+)"', img).group(1)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert 'loading="lazy"' in img and re.search(r'width="\d+" height="\d+"', img)
    figures = sorted(p.name for p in (rep / "figures").glob("*.png"))
    assert len(imgs) == len(figures)  # every figure is on the page, once
    datasets = {k: d for k, d in yaml.safe_load(Path(CONFIG).read_text())["datasets"].items()
                if k not in left_out()}
    retargeted = sorted(k for k, d in datasets.items() if "retarget" in d)
    fingertip_hands = [k for k in retargeted if datasets[k]["retarget"]["source"] == "kinect"]
    assert retargeted, "the demo retargets Kinect and MVNX recordings onto robots"
    aligned = sorted(k for k, d in datasets.items() if "align" in d)
    special = [m["kind"] for d in datasets.values() for m in d["models"].values()
               if m.get("kind") in ("mfpca", "manipulation")]
    assert aligned and sorted(set(special)) == ["manipulation", "mfpca"]
    generating = sorted(f"{k}/{m}" for k, d in datasets.items() for m, c in d["models"].items()
                        if "generate" in c)
    kinds_of = {k: {c.get("kind", "pca") for c in d["models"].values()} for k, d in datasets.items()}
    # a generating model: one figure against its demonstration; a VAE's motions between key
    # configurations: the latent map and the motions; a primitive: also its adaptation panel
    latent_gen = [g for g in generating
                  if datasets[g.split("/")[0]]["models"][g.split("/")[1]]["kind"] == "vae"]
    vmps = [k for k, d in datasets.items() for c in d["models"].values() if c.get("kind") == "vmp"]
    swept = [k for k, d in datasets.items() if any("sweep" in c for c in d["models"].values())]
    trained = [k for k, ks in kinds_of.items() if ks & {"ae", "vae", "cvae"}]
    gloves = [k for k in datasets if f"{k}_decoded_grid.png" in figures]
    assert {"grasps", "glove_bag", "glove_ros2"} <= set(gloves)  # 22 glove joints: drawn from the hand model
    # issue 16: per grasping dataset ε per grasp type and a picture per grasp type and source;
    # per learning dataset the PI² curve
    grasp_table = pd.read_parquet(rep / "grasp.parquet")
    pictures = len(grasp_table[["dataset", "source", "grasp_type"]].drop_duplicates())
    learning = [k for k, d in datasets.items() if (d.get("grasp") or {}).get("learning")]
    grasping = [k for k, d in datasets.items() if d.get("grasp")]
    assert set(grasp_table.dataset) == set(grasping)
    assert len(figures) == (4 * len(datasets) + len(retargeted) + len(fingertip_hands) + len(aligned)
                            + len(special)
                            + len(generating) + len(latent_gen) + 4 * len(vmps) + len(swept)
                            + len(trained) + len(gloves) + len(grasping) + pictures + len(learning))
    # the page: what did not hold first, then the headline table, one section per dataset
    assert html.index('id="summary"') < html.index('id="headline"') < html.index('id="datasets"')
    for d in datasets:
        assert f'<section id="ds-{d}"' in html and f'href="#ds-{d}"' in html
    assert 'id="not-used"' in html and 'id="glossary"' in html
    gen = pd.read_parquet(rep / "generate.parquet")
    assert [f"{d}/{m}" for d, m in zip(gen.dataset, gen.model, strict=True)] == generating
    assert set(gen.kind) == {"pca", "manipulation", "mfpca", "latent_paths", "vmp", "cvae_postures"}
    assert (gen.with_demonstration > 0).all()
    assert (gen.gen_error_pct > 0).all()
    assert ((gen.clipped_frames_pct >= 0) & (gen.clipped_frames_pct <= 100)).all()
    assert "Generated motions" in html
    al = pd.read_parquet(rep / "align.parquet")
    assert sorted(set(al.dataset)) == aligned and (al.variance_aligned < al.variance_time_normalised).all()
    assert "Time alignment" in html
    assert [f"{d}_retargeted_frame.png" for d in retargeted] == [f for f in figures if "retargeted" in f]
    rt = pd.read_parquet(rep / "retarget.parquet")
    assert list(rt.dataset) == retargeted and "Retargeting" in html
    robots = {"ub_hand_iv", "kuka_lwr4p", "kit_prosthesis"}  # (vmp_*: the primitives' grasps)
    assert rt[rt.dataset == "vmp_prosthesis"].recordings.iloc[0] > 0
    urdf_hands = {"schunk_svh", "schunk_svh_glove", "shadow_hand", "allegro_hand"}
    assert set(rt.robot) == robots | (urdf_hands if not left_out() else set())
    assert ((rt.converged_pct >= 0) & (rt.converged_pct <= 100)).all() and (rt.frames > 0).all()
    hands = rt[rt.source == "kinect"]
    assert (hands.residual_mean_mm > 0).all() and (hands.residual_max_mm >= hands.residual_p95_mm).all()
    assert (hands.residual_p95_mm >= hands.residual_p50_mm).all() and hands.alt_mapping.notna().all()
    assert (rt.max_step_rad >= 0).all()
    # issue 15: the residual distributions of every hand, and the SVH's two couplings compared
    assert [f"{d}_retarget_residuals.png" for d in hands.dataset] == [f for f in figures if "residuals" in f]
    assert rt.set_index("dataset").loc["kinect_ub", "assumptions"].startswith("joint limits")
    if not left_out():
        coupling = pd.read_parquet(rep / "coupling.parquet")
        assert set(coupling.dataset) == {"kinect_svh", "grasps_svh", "vmp_svh"}
        assert "SVH coupling" in html
    m = pd.read_parquet(rep / "metrics.parquet")
    from synpipe.core.metric_names import METRICS, unregistered
    from synpipe.models._metrics import METRIC_COLUMNS

    assert list(m.columns) == METRIC_COLUMNS
    assert set(m.dataset) == set(datasets)
    # every metric of the demo is in the glossary, with its units; the glossary is in the file
    assert unregistered(m.metric) == []
    ju = dict(zip(m.dataset, m.joint_units, strict=True))
    assert all(u == METRICS[n].units_for(ju[d]) for d, n, u in zip(m.dataset, m.metric, m.units, strict=True))
    glossary = json.loads(pq.read_schema(rep / "metrics.parquet").metadata[b"synpipe.glossary"])
    assert {g["metric"] for g in glossary} == set(METRICS)
    assert not m.metric.str.contains("time").any()  # wall-clock times are in the lock file
    # no empty tables: each table written has rows, and the page lists exactly those written
    tables = sorted(p.name for p in rep.glob("*.parquet"))
    assert all(len(pd.read_parquet(rep / t)) for t in tables)
    assert "sweep.parquet" in tables and "metrics.parquet" in tables
    assert sorted(set(re.findall(r'href="([a-z_]+\.parquet)"', html))) == tables
    # never NaN or inf: an undefined number ("synergies needed for 90 %" on a split where no count
    # reaches it, or of a neural model, which has one latent size) has no row
    assert np.isfinite(m.value.to_numpy(dtype=float)).all()
    neural = {k for d in datasets.values() for k, c in d["models"].items()
              if c.get("kind") in ("ae", "vae", "cvae", "gplvm")}
    n90 = m[m.metric == "n_synergies_for_90pct"]
    assert not set(n90[n90.split == "train"].model) & neural
    kinds = set()
    from scipy.io import loadmat

    for f in (rep / "models").glob("*.json"):
        model = json.loads(f.read_text())
        kinds.add(model["kind"])
        mat = loadmat(f.with_suffix(".mat"))  # docs/exports.md: S where the model is linear, else a note
        assert str(mat["kind"][0]) == model["kind"], f.name
        assert ("S" in mat) == (model["kind"] in ("pca", "vmp", "manipulation")), f.name
        assert "S" in mat or "no " in str(mat["note"][0]), f.name
        assert {"joint_names", "mean", "explained_variance_ratio", "units", "n_synergies"} <= set(model)
        if model["kind"] == "pca":
            assert len(model["components"]) == model["n_synergies"]
            assert all(len(c) == len(model["joint_names"]) for c in model["components"])
        elif model["kind"] == "mfpca":  # every component kept; the headline uses n_synergies
            assert len(model["eigenfunctions"]) >= model["n_synergies"]
            assert all(len(e) == len(model["joint_names"]) for e in model["eigenfunctions"])
        elif model["kind"] == "manipulation":
            assert model["n_synergies"] == model["n_grasp_synergies"] + model["n_manipulation_synergies"]
            assert len(model["E"]) == len(model["joint_names"])
        elif model["kind"] == "vmp":  # a primitive per grasp type on the synergy basis
            assert len(model["components"]) == model["n_synergies"]
            for prim in model["primitives"].values():
                k = prim["n_kernels"]
                assert len(prim["weight_mean"]) == k and len(prim["weight_cov"]) == k * model["n_synergies"]
        elif model["kind"] == "gplvm":
            from synpipe.io.torch_models import load_torch_model

            gp = load_torch_model(rep / model["weights"].split(" ")[0])
            assert type(gp).__name__ == "SynergyGPLVM"
            assert gp.n_latent == model["n_synergies"]
        else:  # ae / vae / cvae: the weights beside the description, reloadable in one call
            from synpipe.io.torch_models import load_torch_model

            net = load_torch_model(rep / model["weights"].split(" ")[0])
            assert net.n_latent == model["n_synergies"] and type(net).__name__.lower().endswith(model["kind"])
    assert kinds == {"pca", "mfpca", "manipulation", "ae", "vae", "cvae", "gplvm", "vmp"}
    assert sorted(p.stem for p in (rep / "data").glob("*.h5")) == sorted(datasets)
    bim = json.loads((rep / "models" / "bimanual.pca_pos.json").read_text())
    assert bim["joint_names"][0] == "LSx_joint" and len(bim["joint_names"]) == 14
    for s in bim["synergy_ranges"]:  # min/max configurations inside the MMM limits
        assert s["alpha_min"] < 0 < s["alpha_max"]


def test_headline_tables_match_expected(demo_ws: Path) -> None:
    tol = yaml.safe_load(TOLERANCES.read_text())
    problems = []
    for name, df in tables_from_report(demo_ws / "reports" / "demo").items():
        path = EXPECTED / f"demo_small_{name}.csv"
        assert path.is_file(), f"{path} missing: run `make tables`"
        problems += compare(name, df, pd.read_csv(path), tol[name])
    assert not problems, "\n".join(problems[:20])


def test_reproduction_check_of_the_configs_ci_affords(demo_ws: Path, tmp_path: Path) -> None:
    """`make reproduce-check`'s configs (tests/expected/reproduce/tolerances.yaml) on the small
    corpus, in a copy of the demo's workspace (its cache serves what they share with the demo),
    against tests/expected/reproduce/small.csv; every paper value of those configs has its row on
    the page, a verdict, and the paper's source."""
    import expected_reproduce

    from synpipe.reproduce.judge import VERDICTS
    from synpipe.reproduce.runner import load_paper_values

    ws = tmp_path / "ws"
    shutil.copytree(demo_ws, ws, symlinks=True)
    (ws / "configs").mkdir()
    tol = yaml.safe_load((expected_reproduce.EXPECTED / "tolerances.yaml").read_text())
    for name in tol["configs"]:
        shutil.copy(REPO / "configs" / f"{name}.yaml", ws / "configs")
    rows, table, page = expected_reproduce.run_small(ws, progress=lambda line: None)
    problems = expected_reproduce.check(table)
    assert not problems, "\n".join(problems[:20])
    entries = [e for e in load_paper_values() if e.config in tol["configs"]]
    assert sorted(rows.id) == sorted(e.id for e in entries)
    assert set(rows.verdict) <= set(VERDICTS) and rows.source.str.startswith("seed ").all()
    html = page.read_text()
    assert all(e.id in html or e.what in html for e in entries)
    assert pd.read_parquet(page.parent / "reproduction.parquet").id.tolist() == rows.id.tolist()


def test_compare_detects_a_change(demo_ws: Path) -> None:
    metrics = pd.read_parquet(demo_ws / "reports" / "demo" / "metrics.parquet")
    head = tables_from_metrics(metrics)["headline"]
    off = head.copy()
    off.loc[0, "test_mse"] *= 1.001
    assert compare("headline", off, head, {"default": {"rtol": 1e-6, "atol": 0}})


def test_rerun_skips_everything(demo_ws: Path) -> None:
    r = invoke("run", "--config", CONFIG, *WITHOUT, "-C", str(demo_ws))
    assert r.exit_code == 0, r.output
    assert " started at " not in r.output
    assert r.output.count("skipped") >= 17


def test_status_and_dry_run(demo_ws: Path) -> None:
    r = invoke("status", "--config", CONFIG, *WITHOUT, "-C", str(demo_ws))
    assert r.exit_code == 0 and "fresh" in r.output and "stale" not in r.output
    r = invoke("run", "--dry-run", "--force", "fit:grasps/pca_pos", "--config", CONFIG, *WITHOUT,
               "-C", str(demo_ws))
    assert r.exit_code == 0, r.output
    assert "would run" in r.output and "evaluate:grasps/pca_pos" in r.output


def test_model_param_change_reruns_only_that_fit(demo_ws: Path, tmp_path: Path) -> None:
    cfg = yaml.safe_load(Path(CONFIG).read_text())
    cfg["datasets"]["grasps"]["models"]["pca_pos"]["n_synergies"] = 4
    cfg["report"]["title"] = "another title (cosmetic)"
    p = tmp_path / "changed.yaml"
    p.write_text(yaml.safe_dump(cfg))
    ws = tmp_path / "ws"
    shutil.copytree(demo_ws, ws, symlinks=True)
    # up to evaluate: the report's re-run (its input changed) is the cache tests' to check, and
    # drawing its 81 figures again was most of this test's minute
    r = invoke("evaluate", "--config", str(p), *WITHOUT, "-C", str(ws))
    assert r.exit_code == 0, r.output
    ran = [line.split()[1] for line in r.output.splitlines()
           if line.startswith("[") and " started at " in line]
    assert ran == ["fit:grasps/pca_pos", "evaluate:grasps/pca_pos"]


def test_help_on_every_command() -> None:
    for cmd in ["demo", "run", "ingest", "calibrate", "derive", "split", "fit", "evaluate",
                "report", "status"]:
        r = invoke(cmd, "--help")
        assert r.exit_code == 0 and "--help" in r.output, cmd


def test_fit_keeps_synergy_coefficients_of_every_recording(demo_ws: Path) -> None:
    import h5py
    import numpy as np

    lock = yaml.safe_load((demo_ws / "data/processed/locks/demo.lock.yaml").read_text())
    key = lock["stages"]["fit:grasps/pca_pos"]["key"]
    entry = demo_ws / "data/processed/objects" / key[:2] / key
    model = json.loads((entry / "model.json").read_text())
    with h5py.File(entry / "coefficients.h5") as f:
        assert f.attrs["n_synergies"] == model["n_synergies"] == 6
        splits = {g.attrs["split"] for g in f["recordings"].values()}
        assert splits == {"train", "val", "test"} and len(f["recordings"]) == 32
        rec = next(iter(f["recordings"].values()))
        alpha = rec["alpha"][()]
    assert alpha.shape[1] == 6
    # the exported model maps the coefficients back to postures of the right size
    mean, scale = np.array(model["mean"]), np.array(model["scale"])
    posture = mean + scale * (alpha @ np.array(model["components"]))
    assert posture.shape == (alpha.shape[0], 22) and np.isfinite(posture).all()


def test_out_of_core_pca_equals_in_memory_pca_on_every_demo_dataset(demo_ws: Path) -> None:
    """fit's PCA comes from per-recording moments reduced in a tree; on every PCA model of the
    demo it equals scikit-learn's PCA of the stacked training frames (our fit) to 1e-10."""
    import numpy as np

    from synpipe.core.features import stack_frames
    from synpipe.core.pca import PosturalSynergies
    from synpipe.io.store import read_recordings

    stages = yaml.safe_load((demo_ws / "data/processed/locks/demo.lock.yaml").read_text())["stages"]

    def entry(inst: str) -> Path:
        return demo_ws / "data/processed/objects" / stages[inst]["key"][:2] / stages[inst]["key"]

    checked = []
    for inst, rec in stages.items():
        if not inst.startswith("fit:"):
            continue
        with load_model(entry(inst) / "model.npz") as z:
            if z.kind != "pca":
                continue
            got = {k: z[k] for k in ("mean", "scale", "components", "explained_variance",
                                     "explained_variance_ratio")}
            features, standardize = str(z["features"]), bool(np.any(z["scale"] != 1))
        (store,) = rec["inputs"]["recordings"]
        (split,) = rec["inputs"]["split"]
        assign = json.loads((entry(split) / "split.json").read_text())["assignment"]
        recs = read_recordings(entry(store) / "recordings.h5", [k for k, v in assign.items() if v == "train"])
        ref = PosturalSynergies(standardize=standardize).fit(stack_frames(recs, features))
        for name, value in got.items():
            np.testing.assert_allclose(value, getattr(ref, f"{name}_"), rtol=0, atol=1e-10,
                                       err_msg=f"{inst} {name}")
        checked.append(inst)
    assert len(checked) >= 8, checked  # every dataset's pca_pos / pca_posvel


def test_demo_grasps_in_simulation(demo_ws: Path) -> None:
    """Issue 16: the recorded and the synergy primitives' grasps executed in MuJoCo on the human
    hand (and the SVH where its URDF is there), ε per grasp type, the PI² learning curve, pictures."""
    rep = demo_ws / "reports" / "demo"
    grasps = pd.read_parquet(rep / "grasp.parquet")
    assert {"dataset", "model", "source", "recording", "grasp_type", "object", "hand", "epsilon", "success",
            "n_contacts", "max_penetration_mm", "seconds", "verdict"} <= set(grasps.columns)
    human = grasps[grasps.hand == "human"]
    assert {"recorded", "generated:vmp"} == set(human.source)
    assert len(human[human.source == "recorded"]) == 32  # every demo grasp
    assert ((grasps.epsilon >= 0) & np.isfinite(grasps.epsilon)).all()
    assert (grasps.success <= (grasps.n_contacts > 0)).all()  # nothing holds without a contact
    assert (grasps.verdict == "ok").sum() <= grasps.success.sum()
    if "grasps_svh" not in left_out():
        svh = grasps[grasps.hand == "schunk_svh"]
        assert {"recorded", "generated:vmp"} == set(svh.source)
    learning = pd.read_parquet(rep / "grasp_learning.parquet")
    assert set(learning.dataset) == {"grasps"}
    assert learning["update"].max() == 4 and (learning["update"] == 0).sum() == len(learning.object.unique())
    html = (rep / "index.html").read_text()
    assert "Grasps in simulation" in html and "Learning in synergy space" in html
    figures = {p.name for p in (rep / "figures").glob("*.png")}
    assert {"grasps_grasp_epsilon.png", "grasps_grasp_learning.png"} <= figures
    pictures = [f for f in figures if f.startswith("grasps_grasp_recorded__")]
    assert len(pictures) == len(human.grasp_type.unique())  # the best of each type


def test_latent_spaces_report_table2_sweep_and_smoothness(demo_ws: Path) -> None:
    import numpy as np

    rep = demo_ws / "reports" / "demo"
    metrics = pd.read_parquet(rep / "metrics.parquet")
    motions = metrics[metrics.metric == "motion_mse"]
    # Table II: two example actions x (reconstruction, euclidean, riemannian) x two references
    # (the reconstruction has none against itself), for the posture and posture+velocity VAEs
    for model in ("vae_pos", "vae_posvel"):
        m = motions[(motions.dataset == "bimanual") & (motions.model == model)]
        assert len(m) == 2 * (2 + 2 + 1), m
        assert m.task.nunique() == 2 and set(m.condition) == {"ground_truth", "reconstruction"}
        assert set(m.method) == {"reconstruction", "euclidean", "riemannian"} and set(m.units) == {"rad²"}
        assert np.isfinite(m.value).all() and (m.value >= 0).all()
    lock = yaml.safe_load((demo_ws / "data/processed/locks/demo.lock.yaml").read_text())
    key = lock["stages"]["generate:bimanual/vae_pos"]["key"]
    gen = json.loads((demo_ws / "data/processed/objects" / key[:2] / key / "generate.json").read_text())
    assert gen["geodesics"] and gen["geodesics_not_longer"] == len(gen["geodesics"])
    sweep = pd.read_parquet(rep / "sweep.parquet")  # long: dataset, model, dim, metric, value, units
    assert list(json.loads(pq.read_schema(rep / "sweep.parquet").metadata[b"synpipe.columns"])) == list(
        sweep.columns)
    pca = sweep[(sweep.dataset == "bimanual") & (sweep.model == "pca_pos")]
    mse, pct = (pca[pca.metric == m].set_index("dim").value for m in ("mse", "error_pct"))
    assert set(zip(pca.metric, pca.units, strict=True)) == {("mse", "rad²"), ("error_pct", "%")}
    assert mse.index.tolist() == pct.index.tolist() == list(range(1, 15))
    # PCA with every component reconstructs exactly; seed 000's Fig. 2 is in % of the max angle
    assert mse[14] < 1e-20 and pct[14] < 1e-8 and 1 < pct[1] < 100 and pct.is_monotonic_decreasing
    smooth = metrics[metrics.metric == "latent_smoothness_S"]
    assert {"pca_pos3", "vae_pos", "cvae_pos", "gplvm_pos"} <= set(smooth[smooth.dataset == "grasps"].model)
    assert (smooth.value > 0).all()
    figures = {p.name for p in (rep / "figures").glob("*.png")}
    assert {"bimanual_latent_dimension.png", "bimanual_vae_pos_latent_map.png",
            "bimanual_vae_pos_motions.png", "grasps_decoded_grid.png", "bimanual_training.png"} <= figures


def test_demo_report_flags_what_does_not_hold(demo_ws: Path) -> None:
    """Issues 12 and 15: what does not hold is marked fail on the page and in quality.parquet, and
    each verdict follows the numbers of the retargeting table, not a fixed list.  Since the arm is
    solved in time order with the branch chosen over the whole recording, the arm MFPCA
    generalises (no variance-gap fail), while the KUKA keeps the steps its joint limits force."""
    rep = demo_ws / "reports" / "demo"
    q = pd.read_parquet(rep / "quality.parquet")
    fails = q[q.status == "fail"]
    rt = pd.read_parquet(rep / "retarget.parquet").set_index("dataset")
    from synpipe.config import load_config

    fail_p95 = load_config(Path(CONFIG)).quality.retarget_residual_p95.fail
    for ds in rt.index[rt.residual_p95_mm.notna()]:
        flagged = ((fails.dataset == ds) & (fails.check == "retarget_residual_p95")).any()
        assert flagged == (rt.loc[ds, "residual_p95_mm"] > fail_p95), ds
    if "kinect_svh" not in left_out():  # 9 coupled motors cannot put 5 tips on the human's
        assert "retarget_converged" in set(fails[fails.dataset == "kinect_svh"].check)
    assert "variance_gap" not in set(fails[(fails.dataset == "mvnx_kuka") & (fails.model == "mfpca")].check)
    assert rt.loc["mvnx_kuka", "step_flagged_frames"] > 0  # every step over 0.2 rad says why
    # the demo's own recordings (glove, MMM) hold: no failed check on them (but the simulated grasps')
    own = fails[fails.dataset.isin(["grasps", "bimanual"]) & (fails.check != "variance_gap")]
    assert not len(own[~own.stage.isin(["grasp", "grasp_learning"])])
    # issue 16: every grasp check follows the grasp table's numbers
    grasps = pd.read_parquet(rep / "grasp.parquet")
    limit = load_config(Path(CONFIG)).quality.grasp_dropped.fail
    for (ds, src), g in grasps.groupby(["dataset", "source"]):
        model = "" if src == "recorded" else src.partition(":")[2]
        row = q[(q.dataset == ds) & (q.model == model) & (q.check == "grasp_dropped")]
        assert len(row) == 1, (ds, src)
        assert row.value.iloc[0] == pytest.approx(100 * (1 - g.success.mean()))
        assert (row.status.iloc[0] == "fail") == (row.value.iloc[0] > limit)
    html = (rep / "index.html").read_text()
    assert "mvnx_kuka" in html.split("Headline numbers")[0]  # listed before the headline table


#: the estimator synpipe.load_model gives for an export of each model kind (docs/python-api.md)
ESTIMATORS = {"pca": "PosturalSynergies", "mfpca": "MFPCA", "manipulation": "ManipulationSynergies",
              "vmp": "SynergyPrimitives", "ae": "SynergyAE", "vae": "SynergyVAE", "cvae": "SynergyCVAE",
              "gplvm": "SynergyGPLVM"}


def test_every_export_of_the_demo_loads_with_the_python_api(demo_ws: Path) -> None:
    import synpipe

    exports = sorted((demo_ws / "reports" / "demo" / "models").glob("*.json"))
    kinds = {p: json.loads(p.read_text())["kind"] for p in exports}
    assert set(kinds.values()) == set(ESTIMATORS)  # the demo has a model of every kind
    for p, kind in kinds.items():
        assert type(synpipe.load_model(p)).__name__ == ESTIMATORS[kind], p.name
    manip = synpipe.load_model(demo_ws / "reports" / "demo" / "models" / "kinect_ub.manip.json")
    doc = json.loads((demo_ws / "reports" / "demo" / "models" / "kinect_ub.manip.json").read_text())
    assert manip.alpha(np.asarray(doc["mean"])[None]).shape[-1] == doc["n_grasp_synergies"]
