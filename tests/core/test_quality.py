"""The quality verdicts (synpipe.core.quality): thresholds, directions, and the checks of each result."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from synpipe.config import QualityConfig
from synpipe.core.quality import CHECKS, Judge, Status, constant_channels, judge, max_step, worst

DEFAULTS = QualityConfig().model_dump()


@pytest.mark.parametrize(("value", "bad", "expected"), [
    (5.0, "above", (Status.OK, 10.0)), (15.0, "above", (Status.WARN, 10.0)),
    (30.0, "above", (Status.FAIL, 20.0)), (95.0, "below", (Status.OK, 90.0)),
    (80.0, "below", (Status.WARN, 90.0)), (10.0, "below", (Status.FAIL, 50.0)),
])
def test_judge_directions(value: float, bad: str, expected: tuple[Status, float]) -> None:
    limits = {"warn": 10.0, "fail": 20.0} if bad == "above" else {"warn": 90.0, "fail": 50.0}
    assert judge(value, limits, bad) == expected


def test_judge_non_finite_fails_and_missing_thresholds_never_trip() -> None:
    assert judge(math.nan, {"warn": 1.0}, "above")[0] is Status.FAIL
    assert judge(math.inf, {}, "above")[0] is Status.FAIL
    assert judge(1e9, {"warn": None, "fail": None}, "above") [0] is Status.OK
    assert judge(1.0, {"warn": None, "fail": 0.0}, "above") == (Status.FAIL, 0.0)


def test_every_check_has_default_thresholds_in_the_config() -> None:
    assert set(CHECKS) - {"dataset_dropped"} == set(DEFAULTS)
    for name, spec in CHECKS.items():
        assert spec.bad in ("above", "below") and spec.label and spec.what, name


def test_worst() -> None:
    assert worst([]) is Status.OK
    assert worst(["ok", "warn", "ok"]) is Status.WARN
    assert worst([Status.WARN, "fail"]) is Status.FAIL


def hand_summary(converged: int, limit: int, mean: float, p95: float) -> dict:
    return {"dataset": "kinect_x", "kind": "hand", "robot": "hand", "n_frames": 100, "n_converged": converged,
            "n_limit_frames": limit, "tolerance": "0.1 mm",
            "residual_mm": {"mean": mean, "p95": p95, "max": 2 * p95}}


def test_a_retarget_that_misses_fails_and_one_that_follows_is_ok() -> None:
    j = Judge(DEFAULTS)
    j.retarget(hand_summary(2, 99, 28.7, 82.0))  # the demo's SVH before the robot issue
    j.retarget({**hand_summary(99, 3, 0.05, 0.09), "dataset": "good"})
    df = j.frame()
    bad, good = df[df.dataset == "kinect_x"], df[df.dataset == "good"]
    assert set(bad.check) == {"retarget_converged", "retarget_limit_frames", "retarget_residual_mean",
                              "retarget_residual_p95"}
    assert (bad.status == "fail").all() and (good.status == "ok").all()
    msg = bad[bad.check == "retarget_converged"].message.iloc[0]
    assert "2 % of frames" in msg and "< fail threshold 50" in msg


def metrics_for(train_var: float, test_var: float, n_test: int, extra: float = 0.01) -> pd.DataFrame:
    rows = [("train", "cumulative_explained_variance", train_var, 3),
            ("test", "cumulative_explained_variance", test_var, 3), ("test", "n_recordings", n_test, None),
            ("train", "n_synergies_for_90pct", np.nan, None), ("test", "mse", extra, 3)]
    df = pd.DataFrame(rows, columns=["split", "metric", "value", "n_synergies"])
    df["n_synergies"] = df["n_synergies"].astype("Int64")
    df["headline"] = df["n_synergies"].isna() | (df["n_synergies"] == 3)
    return df


def test_a_model_that_does_not_generalise_fails() -> None:
    j = Judge(DEFAULTS)
    j.model_metrics("mvnx_kuka", "mfpca", metrics_for(0.952, 0.580, 4))  # the demo's MFPCA
    df = j.frame().set_index("check")
    assert df.loc["variance_gap", "status"] == "fail"
    assert df.loc["variance_gap", "value"] == pytest.approx(37.2)
    assert df.loc["test_recordings", "status"] == "warn"
    assert df.loc["non_finite", "status"] == "ok"  # an undefined "synergies for 90 %" is not a failure


def test_non_finite_metrics_fail() -> None:
    j = Judge(DEFAULTS)
    j.model_metrics("d", "m", metrics_for(0.9, 0.88, 10, extra=math.inf))
    row = j.frame().set_index("check").loc["non_finite"]
    assert row.status == "fail" and row.value == 1 and "mse" in row.message


def test_max_step_finds_a_branch_flip_and_ignores_unmeasured_values() -> None:
    q = np.linspace(0, 1, 50)[:, None] * np.ones((1, 3))
    q[20:, 1] += np.pi  # a flip of joint 1 at frame 20
    q[5, 2] = np.nan
    step, frame, j = max_step(q)
    assert (frame, j) == (20, 1) and step == pytest.approx(np.pi + 1 / 49)
    assert max_step(q[:1]) == (0.0, 0, 0)


def test_constant_channels() -> None:
    a = np.array([[0.0, 1.0, np.nan, 2.0], [0.0, 2.0, np.nan, 2.0]])
    b = np.array([[0.0, 3.0, np.nan, 2.5]])
    assert constant_channels([a]).tolist() == [True, False, True, True]
    assert constant_channels([a, b]).tolist() == [True, False, True, False]


def test_generated_and_geodesic_checks() -> None:
    j = Judge(DEFAULTS)
    j.generated({"dataset": "d", "model": "m", "clipped_frames_pct": 100.0, "n_generated": 1})
    j.generated({"dataset": "d", "model": "v", "clipped_frames_pct": 0.0, "n_generated": 2,
                 "geodesics": [{}] * 14, "geodesics_converged": 9})
    df = j.frame()
    assert df.set_index(["model", "check"]).loc[("m", "generated_clipped"), "status"] == "fail"
    geo = df.set_index(["model", "check"]).loc[("v", "geodesics_not_converged")]
    assert geo.status == "warn" and "5 of 14" in geo.message
