"""docs/outputs.md lists every measure a run can write, with the unit the code gives it."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavform.disturbances.record import DISTURBANCE_METRICS
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.results.route_measures import ROUTE_METRICS

DOC = (Path(__file__).parents[2] / "docs" / "outputs.md").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("key", "unit"),
    [(k, u) for table in (METRIC_DESCRIPTIONS, DISTURBANCE_METRICS, ROUTE_METRICS)
     for k, (_name, u) in table.items()],
)  # fmt: skip
def test_every_measure_is_documented_with_its_unit(key: str, unit: str) -> None:
    rows = [line for line in DOC.splitlines() if line.startswith(f"| `{key}` |")]
    assert rows, f"{key} missing from docs/outputs.md"
    assert rows[0].rstrip().endswith(f"| {unit} |"), rows[0]
