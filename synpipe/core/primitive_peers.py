"""Peer movement primitives for the VMP comparison: the ProMP and DMP of ``movement_primitives``.

Seed 002 (IV-A) scores a grasp type's VMP by reproducing each of its demonstrations: the
primitive is parameterised by the demonstration (its start and goal, optionally three
via-points at one, two and three quarters of the progress) and compared with it at every
time step, without time shifting.  This module gives the same reproductions from two peers,
so the caller can compute one error for all three primitives; it computes no error itself.

Conventions (the VMP side of the comparison must use the same ones):

- **Phase.** Every demonstration's duration is normalised: its ``n_steps`` samples lie at
  progress ``np.linspace(0, 1, n_steps)``; a reproduction is evaluated on the same grid, so it
  has the demonstration's own length.
- **Via-points.** ``n_via`` via-points at progress ``k / (n_via + 1)``, ``k = 1 .. n_via``
  (``n_via = 3``: 0.25, 0.5, 0.75), their values read from the demonstration by linear
  interpolation on its phase grid (an exact sample where the progress falls on one).

Peers:

- **ProMP** (``movement_primitives.promp.ProMP``): one ProMP per grasp type, learned from all
  its demonstrations at once (``imitate``, EM over the weight distribution; demonstrations of
  different lengths are allowed since each brings its own phase grid).  Each reproduction is
  the mean of the ProMP conditioned (``condition_position``, Gaussian conditioning in weight
  space, one point after the other) on the demonstration's start (phase 0), goal (phase 1) and
  via-points, each with observation covariance ``obs_var * I`` (default 1e-12: practically exact; the
  miss at a conditioning point scales with ``obs_var``, about 2e-7 at 1e-12 on unit-scale data).
- **DMP** (``movement_primitives.dmp.DMP``): a DMP represents *one* trajectory, so a DMP per
  demonstration would simply replay it and is no comparison.  The "one primitive per grasp
  type" analogue is a DMP imitating the type's mean trajectory (demonstrations resampled onto
  the phase grid of the longest one and averaged), with execution time 1 (the phase), then
  configured to each demonstration's start and goal and run open loop on its phase grid.
  DMPs have no via-points: with ``n_via > 0`` :func:`dmp_reproductions` returns ``None``.

In-sample caution: the conditioned ProMP uses the *covariance* of the training weights.  A
training demonstration lies in the span of the others' weight spread, so once a grasp type has
no more than ``(2 + n_via) * n_dims + 1`` demonstrations, conditioning recovers each of them
almost exactly (0.03 % on 5 synthetic demonstrations in 3 dimensions, start/goal only).  For
an out-of-sample score pass held-out demonstrations as ``targets`` (leave-one-out).

``movement_primitives`` (BSD-3) is an optional dependency (the ``bench`` extra; its DMP also
needs ``pytransform3d``).  It is imported only when a peer is fitted; without it a
:class:`~synpipe.errors.DataError` says how to install it.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from synpipe.core.align import resample
from synpipe.errors import DataError

__all__ = ["check_demos", "dmp_reproductions", "peers_available", "promp_reproductions", "via_phases"]

_INSTALL = "pip install 'synpipe[bench]'"


def _import(module: str) -> Any:
    """``movement_primitives.<module>``, or a DataError naming what is missing."""
    try:
        # plain imports too, so that the installed versions (or their absence) are part of the
        # code hash of the stages that compare with the peers (synpipe.engine.codehash)
        import movement_primitives  # noqa: F401
        import pytransform3d  # noqa: F401

        return importlib.import_module(f"movement_primitives.{module}")
    except ImportError as exc:
        missing = (exc.name or "movement_primitives").split(".")[0]
        if missing == "movement_primitives":
            raise DataError(f"movement_primitives is not installed ({_INSTALL})") from None
        raise DataError(f"movement_primitives.{module} needs {missing}, which is not installed "
                         f"({_INSTALL})") from None


def peers_available() -> bool:
    """Whether ``movement_primitives`` can give both peers (ProMP, and DMP with pytransform3d)."""
    try:
        _import("promp")
        _import("dmp")
    except DataError:
        return False
    return True


def check_demos(demos: Sequence[np.ndarray], *, name: str = "demos") -> list[np.ndarray]:
    """Validate the demonstrations of one grasp type; float copies.

    Parameters
    ----------
    demos : sequence of ndarray, each shape (n_steps_i, n_dims)
        At least one; every one with at least 2 steps, the same ``n_dims`` and finite values.
    name : str
        What the messages call the sequence.
    """
    if len(demos) == 0:
        raise DataError(f"{name}: expected at least one trajectory, got none")
    out: list[np.ndarray] = []
    for i, d in enumerate(demos):
        y = np.array(d, dtype=np.float64)
        if y.ndim != 2 or y.shape[0] < 2 or y.shape[1] < 1:
            raise DataError(f"{name}[{i}]: expected shape (n_steps >= 2, n_dims >= 1), got {y.shape}")
        if out and y.shape[1] != out[0].shape[1]:
            raise DataError(f"{name}[{i}]: expected {out[0].shape[1]} dimensions like {name}[0], "
                             f"got {y.shape[1]}")
        if not np.all(np.isfinite(y)):
            raise DataError(f"{name}[{i}]: expected finite values, got NaN or inf")
        out.append(y)
    return out


def _check_targets(targets: Sequence[np.ndarray], n_dims: int) -> list[np.ndarray]:
    ys = check_demos(targets, name="targets")
    if ys[0].shape[1] != n_dims:
        raise DataError(f"targets: expected {n_dims} dimensions like demos, got {ys[0].shape[1]}")
    return ys


def via_phases(n_via: int) -> np.ndarray:
    """Progress of ``n_via`` evenly spaced via-points: ``k / (n_via + 1)``, ``k = 1 .. n_via``."""
    return np.arange(1, n_via + 1, dtype=np.float64) / (n_via + 1)


def _check_params(n_weights: int, n_via: int) -> None:
    if isinstance(n_weights, bool) or not isinstance(n_weights, int | np.integer) or n_weights < 2:
        raise DataError(f"expected n_weights >= 2 (weights per dimension), got {n_weights!r}")
    if isinstance(n_via, bool) or not isinstance(n_via, int | np.integer) or n_via < 0:
        raise DataError(f"expected n_via >= 0 (number of via-points), got {n_via!r}")


def _phase(n_steps: int) -> np.ndarray:
    return np.linspace(0.0, 1.0, n_steps)


def _conditioning_points(y: np.ndarray, n_via: int) -> tuple[np.ndarray, np.ndarray]:
    """Phases (start, goal, via-points) and the demonstration's values there, shape (k, n_dims)."""
    phases = np.concatenate([[0.0, 1.0], via_phases(n_via)])
    grid = _phase(y.shape[0])
    values = np.stack([np.interp(phases, grid, y[:, j]) for j in range(y.shape[1])], axis=1)
    return phases, values


def promp_reproductions(demos: Sequence[np.ndarray], n_weights: int = 20, n_via: int = 0, *,
                        obs_var: float = 1e-12, n_fit_steps: int | None = None,
                        targets: Sequence[np.ndarray] | None = None) -> tuple[list[np.ndarray], float]:
    """Reproduce each demonstration with one ProMP learned from all of them.

    Parameters
    ----------
    demos : sequence of ndarray, each shape (n_steps_i, n_dims)
        The synergy trajectories of one grasp type; lengths may differ.
    n_weights : int
        Radial basis functions per dimension (seed 002 uses 20 for the VMP).
    n_via : int
        Via-points the ProMP is conditioned on besides start and goal (3 in seed 002).
    obs_var : float
        Variance of every conditioning observation (``obs_var * I``).
    n_fit_steps : int or None
        If given, each demonstration is resampled onto this many phase points for the fit
        only (``ProMP.imitate`` builds dense ``(n_dims * n_steps)**2`` matrices per
        demonstration); conditioning and evaluation always use the demonstration itself.
    targets : sequence of ndarray, each shape (n_steps_j, n_dims), or None
        The trajectories to reproduce (condition on and evaluate on); default ``demos``.  Pass
        held-out demonstrations for an out-of-sample score: in-sample, conditioning on
        ``(2 + n_via) * n_dims`` values can pin a training demonstration down exactly once
        there are no more demonstrations than that plus one (see the module notes).

    Returns
    -------
    reproductions : list of ndarray, each shape (n_steps_i, n_dims)
        The conditioned mean trajectory on each demonstration's phase grid.
    fit_time : float
        Seconds spent in ``ProMP.imitate`` (``time.perf_counter``).
    """
    ys = check_demos(demos)
    _check_params(n_weights, n_via)
    targets_ = ys if targets is None else _check_targets(targets, ys[0].shape[1])
    if not obs_var > 0:
        raise DataError(f"expected obs_var > 0, got {obs_var!r}")
    if n_fit_steps is not None and n_fit_steps < 2:
        raise DataError(f"expected n_fit_steps >= 2 or None, got {n_fit_steps!r}")
    promp_mod = _import("promp")

    n_dims = ys[0].shape[1]
    fit_ys = ys if n_fit_steps is None else [resample(y, n_fit_steps) for y in ys]
    promp = promp_mod.ProMP(n_dims=n_dims, n_weights_per_dim=n_weights)
    # ProMP normalises the time arrays it is given in place: hand it fresh ones.
    ts = [_phase(y.shape[0]) for y in fit_ys]
    start = time.perf_counter()
    promp.imitate(ts, fit_ys)
    fit_time = time.perf_counter() - start

    cov = obs_var * np.eye(n_dims)
    out: list[np.ndarray] = []
    for y in targets_:
        cond = promp
        for t, value in zip(*_conditioning_points(y, n_via), strict=True):
            cond = cond.condition_position(value, y_cov=cov, t=float(t), t_max=1.0)
        out.append(np.asarray(cond.mean_trajectory(_phase(y.shape[0])), dtype=np.float64))
    return out, fit_time


def dmp_reproductions(demos: Sequence[np.ndarray], n_weights: int = 20, n_via: int = 0, *,
                      targets: Sequence[np.ndarray] | None = None) -> tuple[list[np.ndarray], float] | None:
    """Reproduce each demonstration with one DMP of the grasp type's mean trajectory.

    Parameters
    ----------
    demos : sequence of ndarray, each shape (n_steps_i, n_dims)
        The synergy trajectories of one grasp type; lengths may differ.
    n_weights : int
        Radial basis functions of the forcing term per dimension.
    n_via : int
        Must be 0 for a result: a DMP cannot be conditioned on via-points.
    targets : sequence of ndarray, each shape (n_steps_j, n_dims), or None
        The trajectories to reproduce (their start, goal and length); default ``demos``.

    Returns
    -------
    None
        If ``n_via > 0`` (after validating the input; nothing is fitted).
    reproductions : list of ndarray, each shape (n_steps_i, n_dims)
        The DMP configured to each demonstration's start and goal, run open loop on its
        phase grid (execution time 1).
    fit_time : float
        Seconds spent in ``DMP.imitate`` (``time.perf_counter``); averaging not included.
    """
    ys = check_demos(demos)
    _check_params(n_weights, n_via)
    targets_ = ys if targets is None else _check_targets(targets, ys[0].shape[1])
    if n_via > 0:
        return None
    dmp_mod = _import("dmp")

    n_dims = ys[0].shape[1]
    n_common = max(y.shape[0] for y in ys)
    mean = np.mean([resample(y, n_common) for y in ys], axis=0)
    dmp = dmp_mod.DMP(n_dims=n_dims, execution_time=1.0, dt=1.0 / (n_common - 1),
                      n_weights_per_dim=n_weights)
    start = time.perf_counter()
    dmp.imitate(_phase(n_common), mean)
    fit_time = time.perf_counter() - start

    out: list[np.ndarray] = []
    for y in targets_:
        grid = _phase(y.shape[0])
        dmp.dt_ = 1.0 / (y.shape[0] - 1)
        dmp.configure(start_y=y[0].copy(), goal_y=y[-1].copy())
        t, run = dmp.open_loop()
        # open_loop steps np.arange(0, 1 + dt, dt): the demo's grid, up to rounding of the last step.
        out.append(np.stack([np.interp(grid, t, run[:, j]) for j in range(n_dims)], axis=1))
    return out, fit_time
