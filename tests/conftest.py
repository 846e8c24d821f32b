"""Shared fixtures: the real data folder (skipped when absent) and rendered pairs."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the tests' own helpers (render.py)

#: ../shared/data beside the project checkout (absent on a user's fresh clone).
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is not present")
    return SHARED_DATA


@pytest.fixture(scope="session")
def rendered_pair():
    from render import render_pair

    return render_pair()


@pytest.fixture(scope="session")
def motorcycle():
    from epipolar.demo import load_motorcycle

    return load_motorcycle()
