"""Shared fixtures and paths."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_REAL = REPO.parent / "shared" / "data" / "real"

needs_real = pytest.mark.skipif(
    not SHARED_REAL.is_dir(),
    reason=f"real recordings not present at {SHARED_REAL} (../shared is only beside CI "
           "and developer checkouts)",
)
