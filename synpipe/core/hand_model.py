r"""A simple kinematic model of the right human hand: fingertips from CyberGlove angles (pure).

The demo corpus uses it to turn the ground-truth glove angles of a grasp into the fingertip
positions a Kinect sees (seed 003, section 2.1; seed 004, section 2.1).

Palm frame
----------
The convention of :mod:`synpipe.io.kinect` (:data:`~synpipe.io.kinect.PANEL_LAYOUT_M`): origin
at the centre of the palm, ``x`` distal (towards the middle finger), ``z`` dorsal (out of the
back of the hand), ``y = z x x``, which on a right hand points to the thumb side.  The metacarpal
heads lie in the plane ``z = 0``.

Fingers (index, middle, ring, little)
-------------------------------------
A planar chain of three phalanges from the MCP joint ``b_f``::

    tip_f = b_f + Rz(a_f) [ L1 u(q_mcp) + L2 u(q_mcp + q_pip) + L3 u(q_mcp + q_pip + q_dip) ]
    u(c) = (cos c, 0, -sin c)

so that flexion (positive angles) bends the finger towards the palm, ``-z``, and a flat hand
(all angles 0) has every finger straight along ``+x``.  ``a_f`` is the abduction, a rotation
about the palm normal ``z`` (positive towards the thumb): the middle finger is the reference
(``a = 0``), the index is at ``+MiddleIndexAb``, the ring at ``-RingMiddleAb`` and the little
finger at ``-(RingMiddleAb + PinkieRingAb)`` (the glove measures the spread between neighbours).
``PalmArch`` (cupping, 4th/5th CMC flexion) then rotates the ring finger by half and the little
finger by the whole angle about the palm's ``x`` axis through the middle finger, which moves
the ulnar side of the hand palmar (``-z``).  ``WristPitch`` and ``WristYaw`` do not move the
fingertips in the palm frame.

Thumb
-----
A chain metacarpal / proximal / distal phalanx from the CMC joint ``b_t``, in a thumb frame
that starts as the palm frame turned by ``beta0 = 40 deg`` about ``z`` (the metacarpal of a flat
hand points distally and to the radial side)::

    R_cmc = Rz(beta0) Ry(ThumbAb) Rx(rho0 - ThumbRotate)
    tip_t = b_t + R_cmc [ Lm x + Rz(-ThumbMPJ) ( Lp x + Rz(-ThumbIJ) Ld x ) ]

``ThumbAb`` (palmar abduction) lifts the metacarpal out of the palm plane towards ``-z``.
MPJ and IJ flexion bend the thumb towards ``-cos(r) y_t + sin(r) z_t`` of the metacarpal's
frame, ``r = ThumbRotate - rho0``: at rest (``rho0 = 30 deg`` of resting roll) across and into
the palm, palmar-ulnar; ``ThumbRotate`` (opposition) rolls the thumb about its metacarpal so
that, once ``ThumbAb`` has lifted it out of the palm, flexion bends it towards the fingers
(``z_t`` then points distally and back to the palm).  With all angles 0 the thumb is straight
and lies in the plane of its CMC joint.

Lengths
-------
Segment lengths are fractions of the hand length (wrist crease to middle fingertip) from
Buchholz, Armstrong & Goldstein (1992), "Anthropometric data for describing the kinematics of
the human hand", Ergonomics 35(3), 261-273 (proximal, middle, distal phalanx; thumb metacarpal,
proximal, distal), times a hand length of 0.19 m, about the median adult male hand
(``hand_length_m`` scales the whole hand, joint positions included).  The MCP joints sit on
the arc of the metacarpal heads, 17-19 mm apart across the palm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from synpipe.core.anthropometry import BUCHHOLZ_RATIOS as _RATIOS
from synpipe.core.anthropometry import HAND_LENGTH_M
from synpipe.joints import CYBERGLOVE_SENSORS

__all__ = ["FINGER_BASES_M", "FINGER_SEGMENTS_M", "HAND_LENGTH_M", "fingertips_from_glove_angles"]

#: Segment lengths in m for :data:`HAND_LENGTH_M`, per finger (thumb: metacarpal, proximal,
#: distal; the others: proximal, middle, distal phalanx).
FINGER_SEGMENTS_M: dict[str, tuple[float, float, float]] = {
    f: (r[0] * HAND_LENGTH_M, r[1] * HAND_LENGTH_M, r[2] * HAND_LENGTH_M)
    for f, r in _RATIOS.items()
}

# MCP joints (index, middle, ring, little) and the thumb CMC in the palm frame, m, for
# HAND_LENGTH_M: the metacarpal heads 17-19 mm apart, the ring and little ones proximal of the
# index and middle ones (their metacarpals are shorter); the thumb CMC near the wrist, radial
# and a little palmar.
_MCP_M = np.array([
    [0.036, 0.025, 0.0],
    [0.036, 0.006, 0.0],
    [0.029, -0.012, 0.0],
    [0.021, -0.029, 0.0],
])
_THUMB_CMC_M = np.array([-0.030, 0.022, -0.012])
#: The thumb CMC and the index, middle, ring and little MCP joints in the palm frame, m, for
#: :data:`HAND_LENGTH_M` (the order of :func:`fingertips_from_glove_angles`; for drawing).
FINGER_BASES_M = np.vstack([_THUMB_CMC_M, _MCP_M])
_THUMB_BETA0 = np.deg2rad(40.0)
_THUMB_RHO0 = np.deg2rad(30.0)
_ARCH_AXIS_Y_M = 0.006  # the palm's x axis through the middle finger

_IDX = {name: k for k, name in enumerate(CYBERGLOVE_SENSORS)}
_FINGERS = (("index", "Index"), ("middle", "Middle"), ("ring", "Ring"), ("little", "Pinkie"))


def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about the x (0), y (1) or z (2) axis, shape (n, 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    if axis == 0:
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == 1:
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    else:
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _along_x(R: np.ndarray, length: float) -> np.ndarray:
    """``R @ (length, 0, 0)`` for rotations (n, 3, 3)."""
    return R[..., :, 0] * length


def fingertips_from_glove_angles(q: ArrayLike, *, hand_length_m: float = HAND_LENGTH_M
                                 ) -> np.ndarray:
    """Fingertip positions in the palm frame from the 22 CyberGlove joint angles.

    Parameters
    ----------
    q : ndarray, shape (n_frames, 22)
        Joint angles in rad, columns :data:`~synpipe.io.glove.CYBERGLOVE_SENSORS`.
    hand_length_m : float
        The subject's hand length; the model (see the module docstring) is scaled by
        ``hand_length_m / HAND_LENGTH_M``.

    Returns
    -------
    tips : ndarray, shape (n_frames, 5, 3)
        Thumb, index, middle, ring and little fingertip in the palm frame, m (the order of
        :data:`synpipe.io.kinect.FINGERTIPS`).

    Raises
    ------
    ValueError
        For a ``q`` of another shape, or a hand length that is not a positive number.
    """
    a = np.asarray(q, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != len(CYBERGLOVE_SENSORS):
        raise ValueError(f"expected glove angles of shape (n_frames, {len(CYBERGLOVE_SENSORS)}), "
                         f"got {a.shape}")
    if not (np.isfinite(hand_length_m) and hand_length_m > 0):
        raise ValueError(f"expected a positive hand_length_m, got {hand_length_m!r}")
    k = hand_length_m / HAND_LENGTH_M
    n = a.shape[0]
    col = {name: a[:, j] for name, j in _IDX.items()}
    tips = np.empty((n, 5, 3))

    # thumb
    r_cmc = _rot(2, np.full(n, _THUMB_BETA0)) @ _rot(1, col["ThumbAb"]) \
        @ _rot(0, _THUMB_RHO0 - col["ThumbRotate"])
    r_mp = r_cmc @ _rot(2, -col["ThumbMPJ"])
    r_ip = r_mp @ _rot(2, -col["ThumbIJ"])
    lm, lp, ld = FINGER_SEGMENTS_M["thumb"]
    tips[:, 0] = k * (_THUMB_CMC_M + _along_x(r_cmc, lm) + _along_x(r_mp, lp)
                      + _along_x(r_ip, ld))

    # fingers
    spread = {
        "index": col["MiddleIndexAb"],
        "middle": np.zeros(n),
        "ring": -col["RingMiddleAb"],
        "little": -(col["RingMiddleAb"] + col["PinkieRingAb"]),
    }
    arch = {"index": None, "middle": None, "ring": 0.5 * col["PalmArch"],
            "little": col["PalmArch"]}
    for f, (finger, glove) in enumerate(_FINGERS):
        c1 = col[f"{glove}MPJ"]
        c2 = c1 + col[f"{glove}PIJ"]
        c3 = c2 + col[f"{glove}DIJ"]
        l1, l2, l3 = FINGER_SEGMENTS_M[finger]
        dx = l1 * np.cos(c1) + l2 * np.cos(c2) + l3 * np.cos(c3)
        dz = -(l1 * np.sin(c1) + l2 * np.sin(c2) + l3 * np.sin(c3))
        ab = spread[finger]
        p = np.column_stack([_MCP_M[f, 0] + dx * np.cos(ab), _MCP_M[f, 1] + dx * np.sin(ab),
                             _MCP_M[f, 2] + dz])
        phi = arch[finger]
        if phi is not None:
            y = p[:, 1] - _ARCH_AXIS_Y_M
            z = p[:, 2]
            p[:, 1] = _ARCH_AXIS_Y_M + y * np.cos(phi) - z * np.sin(phi)
            p[:, 2] = y * np.sin(phi) + z * np.cos(phi)
        tips[:, f + 1] = k * p
    return tips
