"""Sensor and joint name lists and their anatomical ranges: a neutral module.

Readers, models, robots and the report name the CyberGlove's sensors; keeping the list here (not
in the glove reader) means a model or a retargeting does not import every reader through it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CYBERGLOVE_LIMITS", "CYBERGLOVE_SENSORS"]

CYBERGLOVE_SENSORS: tuple[str, ...] = (
    "ThumbRotate", "ThumbMPJ", "ThumbIJ", "ThumbAb",
    "IndexMPJ", "IndexPIJ", "IndexDIJ",
    "MiddleMPJ", "MiddlePIJ", "MiddleDIJ", "MiddleIndexAb",
    "RingMPJ", "RingPIJ", "RingDIJ", "RingMiddleAb",
    "PinkieMPJ", "PinkiePIJ", "PinkieDIJ", "PinkieRingAb",
    "PalmArch", "WristPitch", "WristYaw",
)  # fmt: skip
"""The 22 CyberGlove III sensors, in the order of the Shadow Robot glove config."""

# Anatomical joint ranges in DEGREES (this is the edge; converted to rad below), from
# the typical active range of motion of the human hand and wrist (clinical goniometry
# norms).  Flexion, abduction (spread), thumb rotation towards the palm, ulnar
# deviation and palm arching are positive; hyperextension is negative.
_LIMITS_DEG: dict[str, tuple[float, float]] = {
    "ThumbRotate": (-10.0, 60.0),  # CMC rotation / opposition
    "ThumbMPJ": (-10.0, 55.0),  # MCP flexion 0..55, slight hyperextension
    "ThumbIJ": (-15.0, 80.0),  # IP flexion 0..80, hyperextension ~15
    "ThumbAb": (0.0, 70.0),  # CMC palmar abduction
    "IndexMPJ": (-20.0, 90.0),  # MCP flexion 0..90, hyperextension ~20
    "IndexPIJ": (0.0, 100.0),
    "IndexDIJ": (-5.0, 80.0),
    "MiddleMPJ": (-20.0, 90.0),
    "MiddlePIJ": (0.0, 100.0),
    "MiddleDIJ": (-5.0, 80.0),
    "MiddleIndexAb": (-10.0, 30.0),  # spread between adjacent fingers
    "RingMPJ": (-20.0, 90.0),
    "RingPIJ": (0.0, 100.0),
    "RingDIJ": (-5.0, 80.0),
    "RingMiddleAb": (-10.0, 30.0),
    "PinkieMPJ": (-20.0, 90.0),
    "PinkiePIJ": (0.0, 100.0),
    "PinkieDIJ": (-5.0, 80.0),
    "PinkieRingAb": (-10.0, 30.0),
    "PalmArch": (0.0, 40.0),  # 4th/5th CMC flexion (cupping)
    "WristPitch": (-70.0, 80.0),  # extension 70, flexion 80
    "WristYaw": (-20.0, 30.0),  # radial 20, ulnar 30 deviation
}

CYBERGLOVE_LIMITS: dict[str, tuple[float, float]] = {
    name: (float(np.deg2rad(lo)), float(np.deg2rad(hi))) for name, (lo, hi) in _LIMITS_DEG.items()
}
"""Anatomical range ``(lo, hi)`` in rad of each CyberGlove sensor's joint angle."""
