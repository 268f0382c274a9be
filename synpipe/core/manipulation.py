"""Manipulation synergies: grasp synergies extended for in-hand manipulation (seed 003, 3.3).

Notation of seed 003 (Palli, Ficuciello et al.), with configurations as *rows* here
where the seed writes them as columns:

* C, the grasp set: postures c_i, i = 1 .. n; c̄ its mean (the zero-offset position)
  and F = {c_i − c̄} the grasp offsets.  PCA of F (eq. 1, FFᵀ = ES²Eᵀ) gives E; its
  first columns are the grasp synergies Ê (eq. 2, three in the seed).
* M = {c_ij − c̄ | i = 1 .. n, j = 0 .. m_i}, the whole configuration set: every grasp
  c_i0 = c_i (j = 0) and, for the grasps that admit internal manipulation, their
  manipulation configurations c_ij, j ≥ 1.  Offsets are taken from the *grasp* mean c̄.
* α = Ê⁺M (eq. 5), Q = M − Êα (eq. 6), the part of M outside span(Ê).
* QQᵀ = WK²Wᵀ (eq. 7): the manipulation synergies Ŵ are the leading eigenvectors of
  QQᵀ.  Q is *not* re-centred (eq. 7 is eq. 1 applied to Q as it stands).
* Ê_ext = [Ê Ŵ] (eq. 8); a manipulation configuration is approximated as
  ĉ_ij = c̄ + Êα_i + Ŵβ_ij (eq. 9), β_ij = Ŵ⁺(c_ij − ĉ_i0) (eq. 10), with
  ĉ_i0 = c̄ + Êα_i (eq. 4) the reconstruction of its reference grasp c_i0.

Since Ŵ ⊥ Ê, Ŵ⁺ĉ_i0 = Ŵ⁺c̄, so β_ij = Ŵ⁺(c_ij − c̄) does not depend on the reference
grasp; the reconstruction of eq. 9 does (through α_i, the reference grasp's grasp
coefficients, not those of c_ij itself).

The PCA is :class:`synpipe.core.pca.PosturalSynergies`.  It centres its data, which
eq. 1 does too (F has mean zero), but eq. 7 and the recomputed synergies of Fig. 3 do
not; for those, it is fitted on the symmetrised set {x} ∪ {−x} (padded with zero rows
to at least as many rows as columns), whose mean is zero and whose covariance is
proportional to XᵀX, so its components are the eigenvectors of XᵀX (= QQᵀ in the
seed's column notation) with the same solver and sign convention.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from synpipe.core.pca import PosturalSynergies, reconstruction_curve
from synpipe.errors import DataError

CURVES = ("grasp_on_grasps", "grasp_on_manipulation", "recomputed", "extended", "eq9")


def _fix_signs(B: np.ndarray) -> np.ndarray:
    """Columns of ``B`` with the sign that makes their largest-magnitude entry positive."""
    if B.shape[1] == 0:
        return B
    flip = np.sign(B[np.argmax(np.abs(B), axis=0), np.arange(B.shape[1])])
    return B * np.where(flip == 0, 1.0, flip)


def _uncentred_pca(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvectors of XᵀX, as in eq. 7 (no centring).

    Parameters
    ----------
    X : ndarray, shape (n, p)
        Rows are configurations (offsets); not all zero.

    Returns
    -------
    directions : ndarray, shape (p, p)
        Orthonormal columns, decreasing eigenvalue; directions of zero eigenvalue are
        an arbitrary orthonormal completion.
    ratio : ndarray, shape (p,)
        Eigenvalue over the trace, i.e. the fraction of ‖X‖² along each direction.
    """
    n, p = X.shape
    pad = np.zeros((max(0, p - 2 * n), p))
    model = PosturalSynergies().fit(np.vstack([X, -X, pad]))
    return model.components_.T, model.explained_variance_ratio_


def _postures(x: Any, name: str, d: int | None = None, *, min_rows: int = 0) -> np.ndarray:
    """``x`` as a finite float array of shape (n, d), else a DataError."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or (d is not None and a.shape[1] != d):
        want = f"(n_{name}, {'n_joints' if d is None else d})"
        raise DataError(f"expected {name} of shape {want}, got {a.shape}")
    if a.shape[0] < min_rows:
        raise DataError(f"expected at least {min_rows} rows of {name}, got {a.shape[0]}")
    bad = int(np.count_nonzero(~np.isfinite(a)))
    if bad:
        raise DataError(f"expected finite {name}, got {bad} NaN or infinite values")
    return a


def _reference(reference: Any, n_grasps: int, n_manip: int) -> np.ndarray:
    """Reference grasp index of every manipulation configuration, validated."""
    r = np.asarray(reference)
    if r.shape != (n_manip,):
        raise DataError(f"expected reference of shape ({n_manip},), got {r.shape}")
    if not np.issubdtype(r.dtype, np.integer):
        raise DataError(f"expected integer reference indices, got dtype {r.dtype}")
    out = (r < 0) | (r >= n_grasps)
    if np.any(out):
        raise DataError(f"expected reference indices in [0, {n_grasps}), got {int(r[out][0])}")
    return r.astype(np.intp)


@dataclass(frozen=True, eq=False)
class ManipulationSynergies:
    """Grasp synergies Ê extended by manipulation synergies Ŵ (seed 003, eqs. 2, 8).

    Attributes
    ----------
    mean : ndarray, shape (d,)
        Zero-offset posture c̄, the mean of the grasp set.
    E : ndarray, shape (d, n_grasp)
        Grasp synergies Ê (eq. 2), orthonormal columns, largest grasp variance first.
    W : ndarray, shape (d, n_manip)
        Manipulation synergies Ŵ (eqs. 7, 8), orthonormal columns orthogonal to ``E``.
    grasp_variance_ratio : ndarray, shape (n_grasp,)
        Fraction of the grasp variance ‖F‖² along each grasp synergy.
    manip_variance_ratio : ndarray, shape (n_manip,)
        Fraction of the residual ‖Q‖² (eq. 6) along each manipulation synergy.

    The arrays are read-only copies.
    """

    mean: np.ndarray
    E: np.ndarray
    W: np.ndarray
    grasp_variance_ratio: np.ndarray
    manip_variance_ratio: np.ndarray

    def __post_init__(self) -> None:
        for name in ("mean", "E", "W", "grasp_variance_ratio", "manip_variance_ratio"):
            a = np.array(getattr(self, name), dtype=np.float64)
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        if self.mean.ndim != 1:
            raise DataError(f"expected mean of shape (n_joints,), got {self.mean.shape}")
        d = self.mean.shape[0]
        for name, ratio in (("E", "grasp_variance_ratio"), ("W", "manip_variance_ratio")):
            B, r = getattr(self, name), getattr(self, ratio)
            if B.ndim != 2 or B.shape[0] != d:
                raise DataError(f"expected {name} of shape ({d}, k), got {B.shape}")
            if r.shape != (B.shape[1],):
                raise DataError(f"expected {ratio} of shape ({B.shape[1]},), got {r.shape}")

    @property
    def n_joints(self) -> int:
        """Dimension d of the configuration space."""
        return int(self.mean.shape[0])

    @property
    def E_ext(self) -> np.ndarray:
        """Extended synergy basis Ê_ext = [Ê Ŵ] (eq. 8), shape (d, n_grasp + n_manip)."""
        return np.hstack([self.E, self.W])

    def _as_rows(self, c: Any, name: str) -> tuple[np.ndarray, bool]:
        a = np.asarray(c, dtype=np.float64)
        single = a.ndim == 1
        a = _postures(a[None, :] if single else a, name, self.n_joints)
        return a, single

    def alpha(self, C: Any) -> np.ndarray:
        """Grasp synergy coefficients α = Ê⁺(c − c̄) (eqs. 3, 5).

        Parameters
        ----------
        C : array_like, shape (n, d) or (d,)
            Postures (grasps or manipulation configurations).

        Returns
        -------
        ndarray, shape (n, n_grasp) or (n_grasp,)
        """
        X, single = self._as_rows(C, "postures")
        A = (X - self.mean) @ np.linalg.pinv(self.E).T
        return A[0] if single else A

    def grasp_reconstruction(self, C: Any) -> np.ndarray:
        """ĉ = c̄ + Êα (eq. 4), same shape as ``C``."""
        return self.mean + self.alpha(C) @ self.E.T

    def beta(self, c: Any, c_ref: Any) -> np.ndarray:
        """Manipulation synergy coefficients β_ij = Ŵ⁺(c_ij − ĉ_i0) (eq. 10).

        Parameters
        ----------
        c : array_like, shape (n, d) or (d,)
            Manipulation configurations c_ij.
        c_ref : array_like, shape (n, d) or (d,)
            Their reference grasps c_i0 as measured; ĉ_i0 = c̄ + Êα_i0 (eq. 4) is formed
            here.  One posture (d,) serves every row of ``c``.

        Returns
        -------
        ndarray, shape (n, n_manip) or (n_manip,)
        """
        X, single = self._as_rows(c, "configurations")
        R, single_ref = self._as_rows(c_ref, "reference grasps")
        if R.shape[0] != X.shape[0] and not single_ref:
            raise DataError(f"expected reference grasps of shape ({X.shape[0]}, {self.n_joints}) "
                             f"or ({self.n_joints},), got {R.shape}")
        B = (X - self.grasp_reconstruction(R)) @ np.linalg.pinv(self.W).T
        return B[0] if single and single_ref else B

    def reconstruct(self, c: Any, c_ref: Any) -> np.ndarray:
        """ĉ_ij = c̄ + Êα_i + Ŵβ_ij (eq. 9), α_i the reference grasp's coefficients.

        Parameters are those of :meth:`beta`; the result has the shape of ``c``
        (rows as many as ``c`` or ``c_ref``).  The grasp synergy part is that of the
        reference grasp, so a displacement c_ij − c_i0 is represented only through
        its component in span(Ŵ); :meth:`project` is the least-squares alternative.
        """
        B = self.beta(c, c_ref)
        return self.grasp_reconstruction(c_ref) + B @ self.W.T

    def project(self, C: Any, k: int | None = None) -> np.ndarray:
        """Least-squares reconstruction c̄ + G G⁺(c − c̄), G the first ``k`` columns of Ê_ext.

        With k = n_grasp + n_manip and Ŵ ⊥ Ê, the coefficients G⁺(c − c̄) are
        [αᵀ βᵀ] with α of ``c`` itself (eq. 5) and β as in eq. 10.
        """
        G = self.E_ext
        k = G.shape[1] if k is None else k
        if not 0 <= k <= G.shape[1]:
            raise DataError(f"expected 0 <= k <= {G.shape[1]} synergies, got {k}")
        G = G[:, :k]
        X, single = self._as_rows(C, "postures")
        out = self.mean + (X - self.mean) @ np.linalg.pinv(G).T @ G.T
        return out[0] if single else out

    def to_json(self) -> dict[str, Any]:
        """Plain lists: ``mean`` (d), ``E`` (d × n_grasp), ``W`` (d × n_manip), the ratios."""
        return {
            "mean": self.mean.tolist(),
            "E": self.E.tolist(),
            "W": self.W.tolist(),
            "grasp_variance_ratio": self.grasp_variance_ratio.tolist(),
            "manip_variance_ratio": self.manip_variance_ratio.tolist(),
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ManipulationSynergies:
        """The inverse of :meth:`to_json`."""
        keys = ("mean", "E", "W", "grasp_variance_ratio", "manip_variance_ratio")
        missing = [k for k in keys if k not in data]
        if missing:
            raise DataError(f"expected key {missing[0]!r} in manipulation synergies, got {sorted(data)}")
        d = len(data["mean"])
        arrays = {k: np.asarray(data[k], dtype=np.float64) for k in keys}
        for k in ("E", "W"):  # an empty list of columns still has d rows
            if arrays[k].size == 0:
                arrays[k] = arrays[k].reshape(d, 0)
        return cls(**arrays)


@dataclass(frozen=True)
class _Fit:
    grasp: PosturalSynergies  # PCA of the grasp set (eq. 1)
    M: np.ndarray  # (n_grasps + n_manipulations, d), offsets from c̄
    W_full: np.ndarray  # (d, d - n_grasp), all eigenvectors of QQᵀ outside span(Ê)
    W_ratio: np.ndarray  # (d - n_grasp,)


def _fit(grasps: Any, manipulations: Any, reference: Any, n_grasp: int) -> _Fit:
    C = _postures(grasps, "grasps", min_rows=2)
    n_g, d = C.shape
    Cm = _postures(manipulations, "manipulations", d, min_rows=1)
    _reference(reference, n_g, Cm.shape[0])
    if not np.any(np.ptp(C, axis=0) > 0):
        raise DataError("expected grasps that differ, got identical postures")
    limit = min(d, n_g)
    if not 1 <= n_grasp <= limit:
        raise DataError(f"expected 1 <= n_grasp <= {limit} (joints {d}, grasps {n_g}), got {n_grasp}")
    grasp = PosturalSynergies().fit(C)  # eq. 1 (F is C − c̄)
    E = grasp.components_[:n_grasp].T  # eq. 2
    M = np.vstack([C, Cm]) - grasp.mean_  # the set M of 3.3
    alpha = M @ np.linalg.pinv(E).T  # eq. 5
    Q = M - alpha @ E.T  # eq. 6
    # eq. 7 in coordinates of an orthonormal basis N of span(Ê)⊥, so that every column
    # of Ŵ, including those of zero eigenvalue, is orthogonal to Ê by construction
    N = np.linalg.svd(E, full_matrices=True)[0][:, n_grasp:]
    if N.shape[1] == 0:
        W_full, ratio = np.zeros((d, 0)), np.zeros(0)
    else:
        Z = Q @ N
        if np.linalg.norm(Z) <= 1e-12 * np.linalg.norm(M):  # Q is round-off only
            raise DataError("expected configurations outside the grasp synergy subspace, "
                             "got a zero residual Q")
        V, ratio = _uncentred_pca(Z)
        W_full = _fix_signs(N @ V)
    return _Fit(grasp=grasp, M=M, W_full=W_full, W_ratio=ratio)


def fit_manipulation_synergies(grasps: Any, manipulations: Any, reference: Any, *, n_grasp: int = 3,
                               n_manip: int = 4) -> ManipulationSynergies:
    """Grasp and manipulation synergies of seed 003 (eqs. 1, 2, 5–8).

    Parameters
    ----------
    grasps : array_like, shape (n_grasps, d)
        The grasp set C, one posture c_i0 per row (at least 2, not all equal).
    manipulations : array_like, shape (n_manipulations, d)
        The manipulation configurations c_ij, j ≥ 1 (at least 1).
    reference : array_like of int, shape (n_manipulations,)
        Row of ``grasps`` of each configuration's base grasp c_i0.  Validated only:
        eqs. 5–8 do not depend on it (it matters to eqs. 9 and 10, see
        :meth:`ManipulationSynergies.reconstruct` and :func:`error_curves`).
    n_grasp : int
        Grasp synergies kept in Ê (3 in the seed), at most min(d, n_grasps).
    n_manip : int
        Manipulation synergies kept in Ŵ (4 in the seed, one per object DoF), at most
        d − n_grasp.

    Returns
    -------
    ManipulationSynergies
        c̄ and Ê from the PCA of the grasp set alone; Ŵ the leading eigenvectors of
        QQᵀ, Q = M − ÊÊ⁺M, M the offsets from c̄ of the grasps *and* the manipulation
        configurations.

    Raises
    ------
    DataError
        On shapes that do not match, NaN or infinite values, reference indices out of
        range or not integers, or more synergies than dimensions.
    """
    fit = _fit(grasps, manipulations, reference, n_grasp)
    d = fit.M.shape[1]
    if not 0 <= n_manip <= d - n_grasp:
        raise DataError(f"expected 0 <= n_manip <= {d - n_grasp} (joints {d} minus n_grasp {n_grasp}), "
                         f"got {n_manip}")
    g = fit.grasp
    return ManipulationSynergies(mean=g.mean_, E=g.components_[:n_grasp].T,
                                 W=fit.W_full[:, :n_manip],
                                 grasp_variance_ratio=g.explained_variance_ratio_[:n_grasp],
                                 manip_variance_ratio=fit.W_ratio[:n_manip])


def _curve(mean: np.ndarray, basis: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Absolute and normalised square error of projecting ``X`` on c̄ + span(basis[:, :k])."""
    k = basis.shape[1]
    model = PosturalSynergies.from_arrays(mean=mean, scale=np.ones(mean.shape[0]), components=basis.T,
                                          explained_variance=np.zeros(k),
                                          explained_variance_ratio=np.zeros(k))
    c = reconstruction_curve(model, X, mean.shape[0])
    return c["mse"] * mean.shape[0], 1.0 - c["cumulative_explained_variance"]


def error_curves(grasps: Any, manipulations: Any, reference: Any, *, n_grasp: int = 3,
                 max_synergies: int | None = None) -> dict[str, np.ndarray]:
    """Square reconstruction error against the number of synergies (seed 003, Figs. 3, 4).

    Every model is c̄ + span(first k columns of a basis), c̄ the grasp mean, and the
    error of a set of configurations is that of their least-squares projection.

    Parameters
    ----------
    grasps, manipulations, reference, n_grasp
        As for :func:`fit_manipulation_synergies`; the manipulation set is M, i.e. the
        grasps and the manipulation configurations together, as in the seed.
    max_synergies : int or None
        Last k; None is min(d, n_grasps), the most the grasp PCA provides.

    Returns
    -------
    dict of ndarray, each shape (max_synergies,)
        ``n_synergies``: k = 1 .. max_synergies.  For each curve NAME, ``NAME`` is the
        absolute square error, the squared error summed over the joints and averaged
        over the configurations of the set (seed 003, 3.3), and ``NAME_normalised``
        that sum of squares over the total squared norm of the set's offsets from c̄,
        so 1 at k = 0 (the seed does not define its normalisation):

        * ``grasp_on_grasps``: grasp synergies on the grasp set (blue line);
        * ``grasp_on_manipulation``: grasp synergies on M (red line);
        * ``recomputed``: synergies recomputed on M, the eigenvectors of MMᵀ (green line);
        * ``extended``: Ê_ext, its first n_grasp columns Ê and then the eigenvectors of
          QQᵀ (eq. 7) (black line);
        * ``eq9``: as ``extended`` but each manipulation configuration reconstructed by
          eq. 9, with the grasp coefficients of its reference grasp (α of the first
          min(k, n_grasp) grasp synergies) and β of eq. 10; grasps are their own
          reference.  Not a projection, so not monotone in general.

        ``recomputed`` is the least error of any k-dimensional basis (Eckart–Young) and
        ``extended`` the least of any that contains Ê, so recomputed ≤ extended, and
        extended at n_grasp + r ≤ recomputed at r.  They coincide only where span(Ê) lies
        in the leading principal subspace of M: the black line "reaches" the green one
        approximately, exactly only for such data.
    """
    fit = _fit(grasps, manipulations, reference, n_grasp)
    g, M = fit.grasp, fit.M
    n_g, d = np.asarray(grasps).shape
    ref = np.concatenate([np.arange(n_g), _reference(reference, n_g, M.shape[0] - n_g)])
    limit = min(d, g.components_.shape[0])
    K = limit if max_synergies is None else max_synergies
    if not 1 <= K <= limit:
        raise DataError(f"expected 1 <= max_synergies <= {limit} (joints {d}, grasps {n_g}), got {K}")
    c_bar = g.mean_
    E_full = g.components_.T
    X = M + c_bar  # the configurations themselves
    bases = {
        "grasp_on_manipulation": E_full,
        "recomputed": _uncentred_pca(M)[0],
        "extended": np.hstack([E_full[:, :n_grasp], fit.W_full]),
    }
    out: dict[str, np.ndarray] = {"n_synergies": np.arange(1, K + 1)}
    out["grasp_on_grasps"], out["grasp_on_grasps_normalised"] = _curve(c_bar, E_full[:, :K], X[:n_g])
    for name, B in bases.items():
        out[name], out[name + "_normalised"] = _curve(c_bar, B[:, :K], X)
    sst = float(np.sum(M**2))
    eq9 = np.empty(K)
    for k in range(1, K + 1):
        kg = min(k, n_grasp)
        model = ManipulationSynergies(mean=c_bar, E=E_full[:, :kg], W=fit.W_full[:, : k - kg],
                                      grasp_variance_ratio=np.zeros(kg),
                                      manip_variance_ratio=np.zeros(k - kg))
        eq9[k - 1] = np.sum((X - model.reconstruct(X, X[ref])) ** 2)
    out["eq9"], out["eq9_normalised"] = eq9 / M.shape[0], eq9 / sst
    return out
