"""The learning-environment tests' fixture: a tiny sweep file of random forests."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def forest_sweep(tmp_path: Path) -> Path:
    """A sweep file of random forests on a 4 s paper scenario (different obstacle counts)."""
    path = tmp_path / "forest.toml"
    path.write_text(
        'base = "paper"\n'
        "seed = 3\n"
        "[set]\n"
        '"simulation.duration" = 4.0\n'
        '"simulation.dt" = 0.05\n'
        "[random]\n"
        '"leader.speed_ref" = { uniform = [20.0, 30.0] }\n'
        "[obstacles]\n"
        'generator = "forest"\n'
        "count = [2, 9]\n"
        "radius = [3.0, 8.0]\n"
        "min_gap = 4.0\n"
        "region = [[30.0, -25.0], [110.0, 25.0]]\n"
    )
    return path
