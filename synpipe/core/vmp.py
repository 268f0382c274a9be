"""Via-point movement primitives (VMP) on synergy trajectories (seed 002, II-B, III-B, IV-A).

Starke & Asfour, "Kinematic Synergy Primitives", learn one VMP per grasp type from the synergy
trajectories of its demonstrations.  The VMP is the one of Zhou, Gao & Asfour, "Learning
via-movement primitives (VMP) for manipulation tasks", Humanoids 2019 (seed 002's ref. 28),
written here from those descriptions.

Phase and time
--------------
A canonical phase ``x`` runs linearly from 1 (start) to 0 (end).  Time is
:math:`t = (1 - x) T / \\tau` with the mean demonstrated duration :math:`T` (``duration_``) and the
temporal scaling :math:`\\tau` (1: demonstrated speed, > 1 faster, < 1 slower), so :math:`\\tau`
changes the duration and never the path.  Public methods that take a position along the motion
use the *progress* :math:`p = 1 - x` in [0, 1] (0 start, 0.25 a quarter into the motion, 1 end):
via-points, :meth:`VMP.at` and :func:`kernel_sweep`.  Only :meth:`VMP.shape` takes the canonical
phase ``x`` itself, as in eq. (1).

Trajectory
----------
:math:`y(x) = h(x) + f(x)` (eq. 2) with the shape modulation :math:`f(x) = \\psi(x)^T w` (eq. 1):
``K`` Gaussian kernels :math:`\\phi_k(x) = \\exp(-h_k (x - c_k)^2)`, normalised to sum to 1 at every
``x``, :math:`\\psi_k = \\phi_k / \\sum_j \\phi_j`, with centres :math:`c_k` evenly spaced over [0, 1]
(``centers_``, spacing :math:`\\Delta c = 1 / (K - 1)`, 1 for K = 1) and one width
:math:`h_k = 1 / (2 (\\mathrm{width} \\cdot \\Delta c)^2)` (``widths_``): the parameter ``width`` is the
kernels' standard deviation in units of the centre spacing (1, the default, gives smooth,
well-overlapping kernels that are still well conditioned; small values such as 0.1 give nearly
disjoint kernels).  ``w`` has shape (K, n_dims), one column per synergy.

Elementary trajectory and via-points
------------------------------------
As in Zhou et al., start, goal and via-points are met by re-fitting the *elementary trajectory*
``h`` while the learned shape ``f`` stays: ``h`` is piecewise linear in the phase through the
knots :math:`h(1) = y_{start} - f(1)`, :math:`h(x_v) = y_v - f(x_v)` for every via-point and
:math:`h(0) = y_{goal} - f(0)`, sorted by phase.  Hence :math:`y(1) = y_{start}`,
:math:`y(x_v) = y_v` and :math:`y(0) = y_{goal}` hold exactly (to rounding: ``(a - b) + b``).
Without via-points ``h`` is the straight line between the two adjusted end points.  A via-point
at progress 0 (1) takes the place of the start (goal); two via-points at the same progress are
an error.

Learning
--------
Every demonstration, shape (n_steps_i, n_dims) with n_steps_i >= 2 frames evenly spaced in time,
is resampled linearly onto ``n_phase`` points of progress ``linspace(0, 1, n_phase)`` (x from 1
to 0).  Its elementary trajectory is the line :math:`h_i(x) = x\\, y_i(1) + (1 - x)\\, y_i(0)`
between its own start and goal, the shape target is :math:`F_i = y_i - h_i` and its weights are
the ridge least-squares solution

.. math:: W_i = \\arg\\min_W \\tfrac{1}{N} \\lVert \\Psi W - F_i \\rVert^2 + \\lambda \\lVert W \\rVert^2,

with the kernel design :math:`\\Psi` (N = ``n_phase`` rows, K columns) and :math:`\\lambda` = ``ridge``
(default 1e-8: the 1/N makes it independent of ``n_phase``; it only guards the solve against
rank deficiency, e.g. K > N or very wide kernels, and biases a well-posed fit by about
:math:`\\lambda` relative to the eigenvalues of :math:`\\Psi^T\\Psi / N`, which are of order 1/K).
It is solved as the stacked least-squares problem :math:`[\\Psi/\\sqrt N; \\sqrt\\lambda I]`, which
keeps the condition number that of :math:`\\Psi` rather than its square.

Weight distribution
-------------------
Seed 002: a grasp type is one grasp strategy, so "each weight of the VMP can be encoded by a
single Gaussian distribution".  The weights of all demonstrations, flattened row-major from
(K, n_dims) to K·n_dims (index ``k * n_dims + j``), are modelled by one Gaussian: mean
``weight_mean_`` (K, n_dims) and full covariance ``weight_cov_`` (K·n_dims, K·n_dims; sample
covariance, divisor n_demos - 1; zero for one demonstration, when :meth:`VMP.sample` refuses).
With fewer demonstrations than weights the covariance is singular; :meth:`VMP.sample` draws in
its range (eigen-decomposition), so novel weights stay in the span of the demonstrated
variation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from synpipe.errors import DataError

__all__ = ["VMP", "error_pct", "goal_from_size", "kernel_sweep", "trajectory_band", "via_point_from_joints"]

Array = NDArray[np.float64]
#: A via-point: (progress in [0, 1], synergy values, shape (n_dims,)).
ViaPoint = tuple[float, ArrayLike]

_JSON_KEYS = ("n_kernels", "width", "ridge", "n_phase", "centers", "widths", "weight_mean",
              "weight_cov", "start_mean", "goal_mean", "duration", "n_demos")


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise DataError(f"expected {name} to be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_positive(value: Any, name: str, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DataError(f"expected {name} to be a number, got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise DataError(f"expected {name} {bound} and finite, got {value!r}")
    return v


def _check_demo(demo: Any, name: str, n_dims: int | None = None) -> Array:
    """A demonstration as a finite float array of shape (n_steps >= 2, n_dims)."""
    a = np.asarray(demo, dtype=np.float64)
    if a.ndim != 2:
        raise DataError(f"expected {name} of shape (n_steps, n_dims), got shape {a.shape}")
    if a.shape[0] < 2:
        raise DataError(f"expected {name} with at least 2 steps, got {a.shape[0]}")
    if a.shape[1] < 1:
        raise DataError(f"expected {name} with at least 1 dimension, got shape {a.shape}")
    if n_dims is not None and a.shape[1] != n_dims:
        raise DataError(f"expected {name} with {n_dims} dimensions, got {a.shape[1]}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"expected finite values in {name}, got NaN or inf")
    return a


def _check_vector(v: Any, name: str, n: int) -> Array:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (n,):
        raise DataError(f"expected {name} of shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"expected finite values in {name}, got NaN or inf")
    return a


def _check_progress(p: Any, name: str) -> Array:
    a = np.atleast_1d(np.asarray(p, dtype=np.float64))
    if a.ndim != 1:
        raise DataError(f"expected {name} as a scalar or 1-D array, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > 1):
        bad = a[~(np.isfinite(a) & (a >= 0) & (a <= 1))][0]
        raise DataError(f"expected {name} in [0, 1], got {float(bad):g}")
    return a


def _resample(demo: Array, n: int) -> Array:
    """Linear resampling of a demo (frames evenly spaced in time) onto n points of progress."""
    src = np.linspace(0.0, 1.0, demo.shape[0])
    dst = np.linspace(0.0, 1.0, n)
    out: Array = np.column_stack([np.interp(dst, src, demo[:, j]) for j in range(demo.shape[1])])
    return out


def _centers(n_kernels: int) -> Array:
    return np.linspace(0.0, 1.0, n_kernels) if n_kernels > 1 else np.array([0.5])


def _kernel_widths(n_kernels: int, width: float) -> Array:
    spacing = 1.0 / (n_kernels - 1) if n_kernels > 1 else 1.0
    return np.full(n_kernels, 1.0 / (2.0 * (width * spacing) ** 2))


def _kernels(x: Array, centers: Array, widths: Array) -> Array:
    """Normalised Gaussian kernels ψ(x), shape (n, K); each row sums to 1."""
    e = -widths[None, :] * (x[:, None] - centers[None, :]) ** 2
    e -= e.max(axis=1, keepdims=True)  # normalisation cancels the shift; avoids 0/0 for narrow kernels
    phi = np.exp(e)
    out: Array = phi / phi.sum(axis=1, keepdims=True)
    return out


class VMP(BaseEstimator):
    """Via-point movement primitive of one grasp type, with a Gaussian over its weights.

    Parameters
    ----------
    n_kernels : int
        K, the number of normalised Gaussian kernels (seed 002 uses 20).
    width : float
        Kernel standard deviation in units of the centre spacing, > 0 (see the module docstring).
    ridge : float
        λ >= 0 of the ridge least-squares fit of the weights.
    n_phase : int
        Points of the common phase grid the demonstrations are resampled onto, >= 2; also the
        default ``n_steps`` of :meth:`trajectory`.

    Attributes
    ----------
    centers_ : ndarray, shape (K,)
        Kernel centres in phase x, evenly spaced over [0, 1].
    widths_ : ndarray, shape (K,)
        Kernel widths h_k of exp(-h_k (x - c_k)^2).
    weights_ : ndarray, shape (n_demos, K, n_dims)
        Weights of every training demonstration (not restored by :meth:`from_json`).
    weight_mean_ : ndarray, shape (K, n_dims)
        Mean weights w̄.
    weight_cov_ : ndarray, shape (K * n_dims, K * n_dims)
        Covariance Σ of the row-major flattened weights (zero for one demonstration).
    start_mean_, goal_mean_ : ndarray, shape (n_dims,)
        Mean first and last frame of the demonstrations.
    duration_ : float
        Mean demonstrated duration T, seconds (1.0 when fitted without durations).
    n_demos_ : int
        Number of training demonstrations.
    n_dims_ : int
        Dimensions (synergies) of the trajectories.
    """

    def __init__(self, n_kernels: int = 20, width: float = 1.0, ridge: float = 1e-8,
                 n_phase: int = 100) -> None:
        self.n_kernels = n_kernels
        self.width = width
        self.ridge = ridge
        self.n_phase = n_phase

    # ------------------------------------------------------------------ fitting

    def fit(self, demos: Sequence[ArrayLike], durations: Sequence[float] | None = None) -> VMP:
        """Learn the weights of every demonstration and their Gaussian.

        Parameters
        ----------
        demos : sequence of ndarray, shape (n_steps_i, n_dims)
            Synergy trajectories of one grasp type, frames evenly spaced in time, any
            n_steps_i >= 2, the same n_dims for all.
        durations : sequence of float, optional
            Duration of every demonstration in seconds (> 0); ``duration_`` is their mean.

        Returns
        -------
        self : VMP

        Raises
        ------
        DataError
            For bad parameters, no demonstrations, a demonstration that is not 2-D, has fewer
            than 2 steps, other dimensions than the first one or NaN/inf values, or durations
            that do not match the demonstrations or are not positive.
        """
        K = _check_int(self.n_kernels, "n_kernels", 1)
        N = _check_int(self.n_phase, "n_phase", 2)
        width = _check_positive(self.width, "width")
        lam = _check_positive(self.ridge, "ridge", allow_zero=True)
        demos = list(demos)
        if not demos:
            raise DataError("expected at least 1 demonstration, got none")
        first = _check_demo(demos[0], "demo 0")
        d = first.shape[1]
        Y = np.stack([_resample(_check_demo(y, f"demo {i}", d), N) for i, y in enumerate(demos)])
        n = Y.shape[0]
        if durations is None:
            duration = 1.0
        else:
            dur = np.asarray(durations, dtype=np.float64)
            if dur.shape != (n,):
                raise DataError(f"expected {n} durations, one per demonstration, got shape {dur.shape}")
            if not np.all(np.isfinite(dur)) or np.any(dur <= 0):
                raise DataError(f"expected durations > 0 s, got {dur[~(np.isfinite(dur) & (dur > 0))][0]:g}")
            duration = float(dur.mean())

        self.centers_ = _centers(K)
        self.widths_ = _kernel_widths(K, width)
        p = np.linspace(0.0, 1.0, N)
        Psi = _kernels(1.0 - p, self.centers_, self.widths_)  # (N, K)
        H = (1.0 - p)[None, :, None] * Y[:, :1, :] + p[None, :, None] * Y[:, -1:, :]
        F = (Y - H).transpose(1, 0, 2).reshape(N, n * d)  # all demos' targets as columns
        A = np.vstack([Psi / np.sqrt(N), np.sqrt(lam) * np.eye(K)])
        B = np.vstack([F / np.sqrt(N), np.zeros((K, n * d))])
        W = np.linalg.lstsq(A, B, rcond=None)[0]  # (K, n * d)
        self.weights_ = W.reshape(K, n, d).transpose(1, 0, 2)
        self.weight_mean_ = self.weights_.mean(axis=0)
        flat = self.weights_.reshape(n, K * d)
        cov = np.cov(flat, rowvar=False).reshape(K * d, K * d) if n > 1 else np.zeros((K * d, K * d))
        self.weight_cov_ = cov
        self.start_mean_ = Y[:, 0, :].mean(axis=0)
        self.goal_mean_ = Y[:, -1, :].mean(axis=0)
        self.duration_ = duration
        self.n_demos_ = n
        self.n_dims_ = d
        return self

    # ------------------------------------------------------------------ evaluation

    def _check_w(self, w: ArrayLike | None) -> Array:
        check_is_fitted(self, "weight_mean_")
        if w is None:
            out: Array = self.weight_mean_
            return out
        a = np.asarray(w, dtype=np.float64)
        want = self.weight_mean_.shape
        if a.shape != want:
            raise DataError(f"expected weights w of shape {want}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise DataError("expected finite weights w, got NaN or inf")
        return a

    def shape(self, x: ArrayLike, w: ArrayLike | None = None) -> Array:
        """Shape modulation f(x) = ψ(x)ᵀ w (eq. 1).

        Parameters
        ----------
        x : array_like, shape (n,)
            Canonical phase, 1 at the start and 0 at the end (not the progress 1 - x).
        w : ndarray, shape (K, n_dims), optional
            Weights; default ``weight_mean_``.

        Returns
        -------
        f : ndarray, shape (n, n_dims)
        """
        W = self._check_w(w)
        xa = _check_progress(x, "phase x")
        out: Array = _kernels(xa, self.centers_, self.widths_) @ W
        return out

    def _knots(self, start: ArrayLike | None, goal: ArrayLike | None,
               via: Sequence[ViaPoint]) -> tuple[Array, Array]:
        """Progress of the knots of h (increasing) and the desired y there, shape (m,), (m, n_dims)."""
        d = self.n_dims_
        y0 = self.start_mean_ if start is None else _check_vector(start, "start", d)
        y1 = self.goal_mean_ if goal is None else _check_vector(goal, "goal", d)
        pts: dict[float, Array] = {0.0: y0, 1.0: y1}
        seen: set[float] = set()
        for i, item in enumerate(via):
            try:
                pv, yv = item
            except (TypeError, ValueError):
                raise DataError(f"expected via-point {i} as (progress, values), got {item!r}") from None
            pf = float(_check_progress(pv, f"via-point {i} progress")[0])
            if pf in seen:
                raise DataError(f"expected via-points at distinct progress, got two at {pf:g}")
            seen.add(pf)
            pts[pf] = _check_vector(yv, f"via-point {i} (progress {pf:g})", d)
        pk = np.array(sorted(pts))
        yk = np.stack([pts[float(q)] for q in pk])
        return pk, yk

    def at(self, progress: ArrayLike, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
           via: Sequence[ViaPoint] = (), w: ArrayLike | None = None) -> Array:
        """The conditioned primitive y = h + f at given progress values.

        Evaluating at a via-point's progress gives that via-point's values exactly (to rounding).

        Parameters
        ----------
        progress : array_like, shape (n,)
            Progress p = 1 - x in [0, 1] (0 start, 1 end).
        start, goal : ndarray, shape (n_dims,), optional
            Default ``start_mean_``, ``goal_mean_``.
        via : sequence of (float, ndarray of shape (n_dims,))
            Via-points (progress in [0, 1], synergy values).
        w : ndarray, shape (K, n_dims), optional
            Weights; default ``weight_mean_``.

        Returns
        -------
        y : ndarray, shape (n, n_dims)

        Raises
        ------
        DataError
            For progress outside [0, 1], start, goal, via-points or weights of the wrong shape,
            or two via-points at the same progress.
        """
        W = self._check_w(w)
        p = _check_progress(progress, "progress")
        pk, yk = self._knots(start, goal, via)
        hk = yk - _kernels(1.0 - pk, self.centers_, self.widths_) @ W  # h at the knots: y - f
        h = np.column_stack([np.interp(p, pk, hk[:, j]) for j in range(hk.shape[1])])
        out: Array = h + _kernels(1.0 - p, self.centers_, self.widths_) @ W
        return out

    def trajectory(self, *, start: ArrayLike | None = None, goal: ArrayLike | None = None,
                   via: Sequence[ViaPoint] = (), tau: float = 1.0, n_steps: int | None = None,
                   w: ArrayLike | None = None) -> tuple[Array, Array]:
        """A timed trajectory of the primitive, conditioned on start, goal and via-points.

        Parameters
        ----------
        start, goal : ndarray, shape (n_dims,), optional
            First and last posture in synergy space; default ``start_mean_``, ``goal_mean_``.
        via : sequence of (float, ndarray of shape (n_dims,))
            Via-points ``(p_v, y_v)``: the trajectory passes ``y_v`` at progress ``p_v`` in [0, 1],
            the fraction of the motion done (0.25 = a quarter into the motion, phase x = 0.75).
        tau : float
            Temporal scaling, > 0: the duration is ``duration_ / tau``; the path is unchanged.
        n_steps : int, optional
            Samples, >= 2, evenly spaced in time; default ``n_phase``.
        w : ndarray, shape (K, n_dims), optional
            Weights, e.g. from :meth:`sample`; default ``weight_mean_``.

        Returns
        -------
        t : ndarray, shape (n_steps,)
            Time in seconds, from 0 to ``duration_ / tau``.
        y : ndarray, shape (n_steps, n_dims)

        Raises
        ------
        DataError
            For tau <= 0, n_steps < 2, and the errors of :meth:`at`.
        """
        check_is_fitted(self, "weight_mean_")
        tau_f = _check_positive(tau, "tau")
        n = self.n_phase if n_steps is None else _check_int(n_steps, "n_steps", 2)
        p = np.linspace(0.0, 1.0, n)
        y = self.at(p, start=start, goal=goal, via=via, w=w)
        return p * (self.duration_ / tau_f), y

    def sample(self, n: int, seed: int = 0) -> Array:
        """Novel weights drawn from N(``weight_mean_``, ``weight_cov_``).

        Parameters
        ----------
        n : int
            Number of weight sets, >= 1.
        seed : int
            Seed of numpy's default generator.

        Returns
        -------
        w : ndarray, shape (n, K, n_dims)

        Raises
        ------
        DataError
            When fitted on a single demonstration (no covariance), or for n < 1.
        """
        check_is_fitted(self, "weight_mean_")
        m = _check_int(n, "n", 1)
        if self.n_demos_ < 2:
            raise DataError(f"expected a weight covariance from at least 2 demonstrations to sample, "
                             f"got {self.n_demos_}")
        evals, evecs = np.linalg.eigh(self.weight_cov_)
        root = evecs * np.sqrt(np.clip(evals, 0.0, None))  # Σ = root rootᵀ, PSD part only
        z = np.random.default_rng(seed).standard_normal((m, root.shape[1]))
        out: Array = self.weight_mean_[None] + (z @ root.T).reshape(m, *self.weight_mean_.shape)
        return out

    def reproduce(self, demo: ArrayLike, n_via: int = 0, w: ArrayLike | None = None) -> Array:
        """The primitive conditioned on a demonstration, on that demonstration's own time steps.

        Start and goal are the demo's first and last frame; ``n_via`` via-points are taken from
        the demo (linear interpolation) at progress ``i / (n_via + 1)``, i = 1..n_via (3: 0.25,
        0.5, 0.75, as in seed 002, IV-A).  No time shifting: step i of the result is at progress
        ``i / (n_steps - 1)``, like step i of the demo.

        Parameters
        ----------
        demo : ndarray, shape (n_steps, n_dims)
        n_via : int
            Via-points taken from the demo, >= 0.
        w : ndarray, shape (K, n_dims), optional
            Weights; default ``weight_mean_``.

        Returns
        -------
        y : ndarray, shape (n_steps, n_dims)
        """
        check_is_fitted(self, "weight_mean_")
        y = _check_demo(demo, "demo", self.n_dims_)
        k = _check_int(n_via, "n_via", 0)
        src = np.linspace(0.0, 1.0, y.shape[0])
        pv = np.arange(1, k + 1) / (k + 1)
        via = [(float(q), np.array([np.interp(q, src, y[:, j]) for j in range(y.shape[1])])) for q in pv]
        return self.at(src, start=y[0], goal=y[-1], via=via, w=w)

    # ------------------------------------------------------------------ export

    def to_json(self) -> dict[str, Any]:
        """The fitted model as plain Python values (``weights_`` of the demonstrations excluded)."""
        check_is_fitted(self, "weight_mean_")
        return {
            "n_kernels": int(self.n_kernels),
            "width": float(self.width),
            "ridge": float(self.ridge),
            "n_phase": int(self.n_phase),
            "centers": self.centers_.tolist(),
            "widths": self.widths_.tolist(),
            "weight_mean": self.weight_mean_.tolist(),
            "weight_cov": self.weight_cov_.tolist(),
            "start_mean": self.start_mean_.tolist(),
            "goal_mean": self.goal_mean_.tolist(),
            "duration": float(self.duration_),
            "n_demos": int(self.n_demos_),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> VMP:
        """A fitted model from :meth:`to_json` output (``weights_`` is not restored).

        Raises
        ------
        DataError
            For a missing key or arrays whose shapes do not fit together.
        """
        missing = [k for k in _JSON_KEYS if k not in data]
        if missing:
            raise DataError(f"expected key {missing[0]!r} in VMP, got {sorted(data)}")
        m = cls(n_kernels=int(data["n_kernels"]), width=float(data["width"]), ridge=float(data["ridge"]),
                n_phase=int(data["n_phase"]))
        K = _check_int(m.n_kernels, "n_kernels", 1)
        wm = np.asarray(data["weight_mean"], dtype=np.float64)
        if wm.ndim != 2 or wm.shape[0] != K:
            raise DataError(f"expected weight_mean of shape ({K}, n_dims), got shape {wm.shape}")
        d = wm.shape[1]
        m.centers_ = _check_vector(data["centers"], "centers", K)
        m.widths_ = _check_vector(data["widths"], "widths", K)
        cov = np.asarray(data["weight_cov"], dtype=np.float64)
        if cov.shape != (K * d, K * d):
            raise DataError(f"expected weight_cov of shape ({K * d}, {K * d}), got shape {cov.shape}")
        m.weight_mean_, m.weight_cov_ = wm, cov
        m.start_mean_ = _check_vector(data["start_mean"], "start_mean", d)
        m.goal_mean_ = _check_vector(data["goal_mean"], "goal_mean", d)
        m.duration_ = _check_positive(data["duration"], "duration")
        m.n_demos_ = _check_int(int(data["n_demos"]), "n_demos", 1)
        m.n_dims_ = d
        return m


def via_point_from_joints(q: ArrayLike, mean: ArrayLike, basis: ArrayLike) -> Array:
    """A joint-space posture projected into synergy space, for use as a via-point, start or goal.

    Parameters
    ----------
    q : ndarray, shape (n_joints,) or (n_postures, n_joints)
        Joint angles, radians (the units of ``mean``).
    mean : ndarray, shape (n_joints,)
        Mean posture of the synergy space (PCA ``mean_``).
    basis : ndarray, shape (n_synergies, n_joints)
        Synergies with orthonormal rows (PCA ``components_``, possibly truncated).

    Returns
    -------
    s : ndarray, shape (n_synergies,) or (n_postures, n_synergies)
        ``(q - mean) @ basis.T``.

    Raises
    ------
    DataError
        For shapes that do not fit, NaN/inf values, or basis rows that are not orthonormal
        (within 1e-6).
    """
    B = np.asarray(basis, dtype=np.float64)
    if B.ndim != 2 or B.shape[0] < 1:
        raise DataError(f"expected basis of shape (n_synergies, n_joints), got shape {B.shape}")
    nj = B.shape[1]
    mu = _check_vector(mean, "mean", nj)
    qa = np.asarray(q, dtype=np.float64)
    if qa.ndim not in (1, 2) or qa.shape[-1] != nj:
        raise DataError(f"expected q of shape ({nj},) or (n_postures, {nj}), got shape {qa.shape}")
    if not (np.all(np.isfinite(qa)) and np.all(np.isfinite(B))):
        raise DataError("expected finite q and basis, got NaN or inf")
    dev = float(np.max(np.abs(B @ B.T - np.eye(B.shape[0]))))
    if dev > 1e-6:
        raise DataError(f"expected a basis with orthonormal rows, got |B Bᵀ - I| up to {dev:.3g}")
    out: Array = (qa - mu) @ B.T
    return out


def error_pct(y_hat: ArrayLike, y: ArrayLike, peak: float) -> float:
    """Representation error in percent of the maximum joint angle (seed 002, IV-A).

    Seed 002 reports the "MSE" over all time steps without time shifting, in percent of the
    maximum finger joint angle; the project's convention for that everywhere is
    ``100 * sqrt(mean((y_hat - y)**2)) / peak``, the RMSE in percent of ``peak``, and that is
    exactly what this returns.

    Parameters
    ----------
    y_hat, y : ndarray, shape (n_steps, n_dims)
        Reproduced and original trajectory (any equal shapes), compared step by step.
    peak : float
        Reference magnitude, > 0: the largest absolute joint angle, in the units of y.

    Returns
    -------
    error : float
        Percent.
    """
    a = np.asarray(y_hat, dtype=np.float64)
    b = np.asarray(y, dtype=np.float64)
    if a.shape != b.shape or a.size == 0:
        raise DataError(f"expected y_hat and y of the same non-empty shape, got {a.shape} and {b.shape}")
    pk = _check_positive(peak, "peak")
    return float(100.0 * np.sqrt(np.mean((a - b) ** 2)) / pk)


def kernel_sweep(demos: Sequence[ArrayLike], n_kernels: Sequence[int], *, width: float = 1.0,
                 ridge: float = 1e-8, n_phase: int = 100, n_via: int = 0,
                 peak: float | None = None) -> Array:
    """Reproduction error of the primitive for several numbers of kernels (seed 002, Fig. 2).

    For every K a :class:`VMP` is fitted on all ``demos`` and each demo is reproduced from the
    mean weights with its own start, goal and ``n_via`` via-points (:meth:`VMP.reproduce`); the
    error is :func:`error_pct` over all time steps of all demos pooled.

    Parameters
    ----------
    demos : sequence of ndarray, shape (n_steps_i, n_dims)
    n_kernels : sequence of int
        The K values, each >= 1.
    width, ridge, n_phase : see :class:`VMP`
    n_via : int
        Via-points per reproduction (seed 002 uses 0 and 3).
    peak : float, optional
        Reference of the percent; default the largest absolute value in ``demos``.

    Returns
    -------
    errors : ndarray, shape (len(n_kernels),)
        Percent, one per K.
    """
    ks = list(n_kernels)
    if not ks:
        raise DataError("expected at least one number of kernels, got none")
    demos = list(demos)
    checked = [_check_demo(y, f"demo {i}") for i, y in enumerate(demos)]
    if not checked:
        raise DataError("expected at least 1 demonstration, got none")
    ref = np.concatenate(checked) if len({c.shape[1] for c in checked}) == 1 else None
    if ref is None:
        raise DataError("expected demonstrations with the same number of dimensions, got "
                         f"{sorted({c.shape[1] for c in checked})}")
    pk = float(np.max(np.abs(ref))) if peak is None else _check_positive(peak, "peak")
    out = np.empty(len(ks))
    for i, k in enumerate(ks):
        vmp = VMP(n_kernels=k, width=width, ridge=ridge, n_phase=n_phase).fit(checked)
        rep = np.concatenate([vmp.reproduce(c, n_via=n_via) for c in checked])
        out[i] = error_pct(rep, ref, pk) if pk > 0 else np.nan
    return out


def goal_from_size(sizes: Sequence[float], goals: np.ndarray) -> dict[str, Any] | None:
    """The least-squares line ``goal = intercept + slope * size`` of a grasp type's final synergy points
    ``goals`` (n, d) on its object sizes (n,), per synergy, to adapt the goal to an object size;
    None with fewer than two distinct (finite) sizes."""
    x = np.asarray(sizes, dtype=np.float64)
    if np.unique(x[np.isfinite(x)]).size < 2 or not np.all(np.isfinite(x)):
        return None
    A = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(A, goals, rcond=None)
    resid = goals - A @ coef
    return {"intercept": coef[0].tolist(), "slope": coef[1].tolist(),
            "object_size_m": sorted(set(x.tolist())),
            "residual_rms": np.sqrt(np.mean(resid ** 2, axis=0)).tolist()}


def trajectory_band(vmp: VMP, progress: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of the primitive at its mean start and goal.

    With start and goal fixed the trajectory is affine in the weights,
    ``y_j(p) = c_j(p) + a(p)^T w_j`` (``a`` = the kernels less their straight-line interpolation
    between the two ends, which the elementary trajectory absorbs), so under the weights' Gaussian
    ``Var y_j(p) = a(p)^T Sigma_jj a(p)`` exactly, with ``Sigma_jj`` the covariance of synergy j's
    column of weights.  ``a`` is read off the primitive itself, one kernel at a time.

    Parameters
    ----------
    vmp : VMP
        Fitted.
    progress : ndarray, shape (n,)
        In [0, 1].

    Returns
    -------
    mean, sd : ndarray, shape (n, n_dims)
    """
    p = np.asarray(progress, dtype=np.float64)
    W = vmp.weight_mean_
    K, d = W.shape
    mean = vmp.at(p)
    a = np.empty((p.shape[0], K))
    for kk in range(K):
        dW = W.copy()
        dW[kk] += 1.0
        a[:, kk] = (vmp.at(p, w=dW) - mean)[:, 0]
    var = np.empty((p.shape[0], d))
    cov = vmp.weight_cov_
    for j in range(d):
        S = cov[j::d, j::d]
        var[:, j] = np.einsum("nk,kl,nl->n", a, S, a)
    return mean, np.sqrt(np.clip(var, 0.0, None))
