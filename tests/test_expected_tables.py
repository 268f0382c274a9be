"""The golden-table comparison itself (tests/expected_tables.py), without running the demo: exact
for the deterministic models, within the measured seed spread for the neural ones, and still
failing when a number is really wrong."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import REPO
from expected_tables import (
    EXPECTED,
    NEURAL_COLUMNS,
    NEURAL_KINDS,
    TOLERANCES,
    clik_datasets,
    clik_tolerances_from_spread,
    compare,
    left_out,
    neural_tolerances_from_spread,
)

TOL = yaml.safe_load(TOLERANCES.read_text())
SPREAD = pd.read_csv(EXPECTED / "neural_spread.csv")
CLIK_SPREAD = pd.read_csv(EXPECTED / "clik_spread.csv")
CONFIG = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
NEURAL = sorted(f"{ds}/{m}" for ds, d in CONFIG["datasets"].items()
                for m, mc in (d.get("models") or {}).items() if mc.get("kind") in NEURAL_KINDS)
KINDS = {f"{ds}/{m}": mc.get("kind", "pca") for ds, d in CONFIG["datasets"].items()
         for m, mc in (d.get("models") or {}).items()}


def table(name: str) -> pd.DataFrame:
    df = pd.read_csv(EXPECTED / f"demo_small_{name}.csv")
    return df[~df.dataset.isin(left_out())].reset_index(drop=True)


def row_keys(df: pd.DataFrame) -> list[str]:
    """``dataset/model`` (``dataset/source`` in the retargeting table): what compare() keys by."""
    return [f"{d}/{m}" for d, m in zip(df.iloc[:, 0], df.iloc[:, 1], strict=True)]


def test_every_neural_model_has_a_measured_tolerance() -> None:
    measured = sorted(set(row_keys(SPREAD)))
    assert measured == NEURAL, "re-run bench/neural_spread.py after changing the demo's models"
    for name in ("headline", "error_curve"):
        assert sorted(TOL[name]["neural"]) == NEURAL
        assert set(row_keys(table(name))) >= set(NEURAL)
    for key, cols in TOL["headline"]["neural"].items():
        assert KINDS[key] in NEURAL_KINDS and set(cols) == set(NEURAL_COLUMNS)


def test_neural_tolerances_follow_the_rule_from_the_spread() -> None:
    """tolerances.yaml holds 3 x the largest relative seed deviation of neural_spread.csv."""
    derived = neural_tolerances_from_spread(SPREAD)
    assert TOL["headline"]["neural"] == derived
    assert TOL["error_curve"]["neural"] == derived
    # the spread file: ten seeds per model on the default kernels, seed 0 under other kernels
    seeds = SPREAD[SPREAD.variant == "default"].groupby(["dataset", "model"]).seed.apply(sorted)
    assert all(s == list(range(10)) for s in seeds)
    assert set(SPREAD.variant) == {"default", "avx2", "compatible", "sse4"}


def test_a_cpu_change_stays_within_the_tolerance() -> None:
    """Seed 0 under other CPU kernels (MKL's AVX2, generic and SSE4.2 code paths) differs from seed 0
    on the default kernels by less than the tolerance."""
    tol = TOL["headline"]["neural"]
    base = SPREAD[(SPREAD.variant == "default") & (SPREAD.seed == 0)].set_index(["dataset", "model"])
    for _, r in SPREAD[SPREAD.variant != "default"].iterrows():
        b = base.loc[(r.dataset, r.model)]
        for c in NEURAL_COLUMNS:
            assert abs(r[c] / b[c] - 1) <= tol[f"{r.dataset}/{r.model}"][c], (r.variant, r.model, c)


def test_the_second_machine_of_issue_12_passes() -> None:
    """The numbers that failed `make test` on a second machine (bimanual ae_pos test MSE 0.001150
    against 0.001287, 11 %) are within the neural tolerance."""
    head = table("headline")
    actual = head.copy()
    i = int(np.flatnonzero((head.dataset == "bimanual") & (head.model == "ae_pos"))[0])
    actual.loc[i, "test_mse"] = 0.001150
    assert compare("headline", actual, head, TOL["headline"]) == []


@pytest.mark.parametrize("name", ["headline", "error_curve"])
def test_neural_rows_pass_within_and_fail_beyond_their_tolerance(name: str) -> None:
    expected = table(name)
    tol = TOL[name]
    keys = row_keys(expected)
    cols = [c for c in NEURAL_COLUMNS if c in expected.columns]
    for i in (i for i, k in enumerate(keys) if k in NEURAL):
        for c in cols:
            rtol = tol["neural"][keys[i]][c]
            e = float(expected.loc[i, c])
            for factor, n_problems in ((0.9, 0), (-0.9, 0), (1.1, 1), (-1.1, 1)):
                actual = expected.copy()
                actual.loc[i, c] = e * (1 + factor * rtol)
                problems = compare(name, actual, expected, tol)
                assert len(problems) == n_problems, (keys[i], c, factor, problems)
            assert f"row {i} ({expected.loc[i, 'dataset']}, {expected.loc[i, 'model']}) {c}" \
                in problems[0] and "a neural row, tolerance" in problems[0]


def test_counts_of_neural_rows_and_deterministic_rows_stay_exact() -> None:
    expected = table("headline")
    tol = TOL["headline"]
    keys = row_keys(expected)
    neural_i = keys.index("bimanual/ae_pos")
    actual = expected.copy()
    actual.loc[neural_i, "n_train"] += 1
    assert len(compare("headline", actual, expected, tol)) == 1
    clik = tol["clik"]
    for i, k in enumerate(keys):
        if k in NEURAL:
            continue
        for c in NEURAL_COLUMNS:  # a change far below any neural tolerance is caught
            if c in clik.get(k, {}):
                continue  # tested below
            actual = expected.copy()
            actual.loc[i, c] = float(expected.loc[i, c]) * (1 + 1e-5)
            problems = compare("headline", actual, expected, tol)
            assert len(problems) == 1 and "neural" not in problems[0], (k, c)


TABLES = ("headline", "error_curve", "retarget")
EXACT = {"headline": ("n_synergies", "n_synergies_85pct", "n_synergies_90pct", "n_train", "n_test"),
         "error_curve": ("n_synergies",), "retarget": ("recordings", "frames", "invalid_frames")}


def test_clik_tolerances_follow_the_rule_from_the_spread() -> None:
    """tolerances.yaml's `clik` sections hold 3 x the largest relative deviation between the CPU
    kernel variants of clik_spread.csv, for the CLIK-retargeted datasets of the demo and no other."""
    derived = clik_tolerances_from_spread(CLIK_SPREAD)
    for name in TABLES:
        assert TOL[name]["clik"] == derived[name], f"python bench/clik_spread.py --tolerances ({name})"
        keys = {k.split("/")[0] for k in TOL[name]["clik"]}
        assert keys <= set(clik_datasets(CONFIG)), name
    assert set(CLIK_SPREAD.cpu_variant) == {"default", "avx2", "sse42", "zen"}
    assert sorted(set(CLIK_SPREAD.dataset)) == clik_datasets(CONFIG) == [
        "kinect_allegro", "kinect_shadow", "kinect_svh", "kinect_ub", "mvnx_kuka"]


@pytest.mark.parametrize("name", TABLES)
def test_clik_spread_moves_no_count_and_covers_the_committed_rows(name: str) -> None:
    """The counts of the CLIK rows are the same under every CPU variant (they stay exact), and each
    variant has the committed table's CLIK rows, in its order."""
    g = CLIK_SPREAD[CLIK_SPREAD.table == name]
    expected = pd.read_csv(EXPECTED / f"demo_small_{name}.csv")
    expected = expected[expected.dataset.isin(clik_datasets(CONFIG))].reset_index(drop=True)
    second = "source" if name == "retarget" else "model"
    for v, rows in g.groupby("cpu_variant"):
        rows = rows.sort_values("row").reset_index(drop=True)
        assert list(rows.dataset) == list(expected.dataset), v
        assert list(rows[second]) == list(expected[second]), v
        for c in EXACT[name]:
            assert np.array_equal(rows[c].to_numpy(float), expected[c].to_numpy(float),
                                  equal_nan=True), (v, c)


@pytest.mark.parametrize("name", TABLES)
def test_clik_rows_pass_within_and_fail_beyond_their_tolerance(name: str) -> None:
    expected = table(name)
    tol = TOL[name]
    keys = row_keys(expected)
    checked = 0
    for i, k in enumerate(keys):
        for c, rtol in tol["clik"].get(k, {}).items():
            e = float(expected.loc[i, c])
            if not np.isfinite(e) or abs(e) * rtol < 10 * tol.get(c, tol["default"])["atol"]:
                continue  # rounding noise (1e-14 at full rank): the table's atol decides
            for factor, n_problems in ((0.9, 0), (-0.9, 0), (1.1, 1), (-1.1, 1)):
                actual = expected.copy()
                actual.loc[i, c] = e * (1 + factor * rtol)
                problems = compare(name, actual, expected, tol)
                assert len(problems) == n_problems, (k, c, factor, problems)
            assert "a CLIK row, tolerance" in problems[0] and "CPU-kernel spread" in problems[0]
            checked += 1
    assert checked, f"no CLIK tolerance in {name}"


def test_the_cpu_change_of_this_round_passes() -> None:
    """The Allegro and Shadow PCA numbers that failed `make test` on an AVX-512 machine against
    tables written without AVX-512 (explained variance 80.4555 against 80.4802 %) are within the
    CLIK tolerance, and a change ten times that is not."""
    head = table("headline")
    i = int(np.flatnonzero((head.dataset == "kinect_allegro") & (head.model == "pca_pos"))[0])
    for value, n_problems in ((80.45553295619084, 0), (80.4802 - 10 * (80.4802 - 80.4555), 1)):
        actual = head.copy()
        actual.loc[i, "explained_variance_pct"] = value
        assert len(compare("headline", actual, head, TOL["headline"])) == n_problems, value
