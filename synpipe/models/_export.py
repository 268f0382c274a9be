"""What every kind's MATLAB export holds (:func:`common_fields`), and the linear synergies of a
PCA basis in SynGrasp's terms (:func:`pca_fields`), for the adapters' ``matlab`` hooks."""

from __future__ import annotations

from typing import Any

import numpy as np

from synpipe.io.matlab import MAT_FORMAT


def common_fields(m: dict[str, Any], *, joint_names: list[str], units: str) -> dict[str, Any]:
    """The fields of every model's MAT-file: what it is and which joints, in which units."""
    return {"format": MAT_FORMAT, "kind": str(m["kind"]), "dataset": str(m["dataset"]),
            "model": str(m["model"]), "joint_names": [str(j) for j in joint_names], "units": units,
            "n_synergies": None if m.get("n_synergies") is None else int(m["n_synergies"])}


def pca_fields(m: dict[str, Any], z: Any) -> dict[str, Any]:
    """SynGrasp's ``S`` and ``qm`` of a PCA basis (``model.npz`` of kind pca or vmp), with the
    encoder ``P`` that gives the coefficients (``z = P * (x - xm)``) and the variances.

    ``S`` is the posture part of the first k synergies in joint units (columns; the components
    times the feature scale), ``qm`` the mean posture: ``q = qm + S * z``.  For posture +
    velocity synergies the coefficients depend on the velocities too: ``P`` then acts on the
    feature vector ``x = [q; qd]`` about ``xm``, and ``S_features`` is the whole basis.
    """
    k, nj = int(z["n_synergies"]), int(z["n_joints"])
    mean, scale, comp = (np.asarray(z[n], dtype=np.float64) for n in ("mean", "scale", "components"))
    names = [str(n) for n in np.asarray(z["feature_names"]).tolist()]
    units = str(z["units"])
    basis = comp[:k].T * scale[:, None]  # (n_features, k): x = xm + basis @ z
    out: dict[str, Any] = {
        **common_fields(m, joint_names=names[:nj], units=units),
        "S": basis[:nj], "qm": mean[:nj],
        "P": comp[:k] / scale[None, :],
        "features": str(z["features"]),
        "eigenvalues": np.asarray(z["explained_variance"], dtype=np.float64),
        "explained_variance_ratio": np.asarray(z["explained_variance_ratio"], dtype=np.float64),
        "standardized": bool(np.any(scale != 1.0)),
        "reconstruction": "q = qm + S * z (z: n_synergies x 1); z = P * (x - xm)",
    }
    if mean.shape[0] > nj:  # posture + velocity
        out.update({"S_features": basis, "xm": mean, "feature_names": names,
                    "feature_units": [units] * nj + [f"{units}/s"] * (mean.shape[0] - nj),
                    "note": "posture + velocity synergies: S is the posture part of each synergy; "
                            "the coefficients need the velocities: z = P * (x - xm), x = [q; qd]"})
    else:
        out["xm"] = mean
    if "limits_lo" in z:
        out["q_min"], out["q_max"] = (np.asarray(z[n], dtype=np.float64) for n in ("limits_lo", "limits_hi"))
    if "synergy_ranges" in z:
        out["z_range"] = np.asarray(z["synergy_ranges"], dtype=np.float64)[:k]
    return out
