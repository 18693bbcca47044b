"""Test set-up shared by every area: offscreen MuJoCo and the path to ../shared."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# Offscreen rendering needs its GL backend chosen before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """``../shared`` when present; tests that need it are skipped (with a message) otherwise."""
    path = Path(os.environ.get("NARROB_SHARED_DIR", REPO.parent / "shared"))
    if not path.is_dir():
        pytest.skip(f"../shared is not beside this checkout ({path}); this test reads its real data")
    return path
