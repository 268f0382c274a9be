"""synpipe: raw hand and arm recordings to kinematic synergies for robots."""

__version__ = "0.1.0"
