"""Shared test fixtures: the real instrument files in ``../shared/real_captures/``."""

from __future__ import annotations

from pathlib import Path

import pytest

#: Real captures from Keysight, Agilent and Rigol instruments (see its ``SOURCES.md``).
REAL = Path(__file__).parents[1].parent / "shared" / "real_captures"


@pytest.fixture
def real_captures() -> Path:
    """The real-captures folder; skips the test when it is absent (a fresh clone)."""
    if not REAL.is_dir():
        pytest.skip(f"real captures not found at {REAL} (present in CI, absent in a clone)")
    return REAL
