"""docs/outputs.md lists every measure a run can write, with the unit the code gives it, the
attitude columns of ``trajectory.parquet`` with their units, and every figure."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavform.disturbances.record import DISTURBANCE_METRICS
from uavform.figures.plots import EXTRA_FIGURES
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.results.report import FIGURE_CAPTIONS
from uavform.results.route_measures import ROUTE_METRICS
from uavform.results.run import ATTITUDE_COLUMNS
from uavform.results.vehicle_measures import VEHICLE_METRICS

DOC = (Path(__file__).parents[2] / "docs" / "outputs.md").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("key", "unit"),
    [(k, u) for table in (METRIC_DESCRIPTIONS, DISTURBANCE_METRICS, ROUTE_METRICS,
                          VEHICLE_METRICS)
     for k, (_name, u) in table.items()],
)  # fmt: skip
def test_every_measure_is_documented_with_its_unit(key: str, unit: str) -> None:
    rows = [line for line in DOC.splitlines() if line.startswith(f"| `{key}` |")]
    assert rows, f"{key} missing from docs/outputs.md"
    assert rows[0].rstrip().endswith(f"| {unit} |"), rows[0]


#: The unit of each column of a vehicle with an attitude (uavform.results.run.ATTITUDE_COLUMNS).
ATTITUDE_UNITS = {"roll": "rad", "pitch": "rad", "yaw": "rad", "thrust": "m/s²", "tilt": "rad"}


@pytest.mark.parametrize("column", ATTITUDE_COLUMNS)
def test_every_attitude_column_is_documented_with_its_unit(column: str) -> None:
    rows = [line for line in DOC.splitlines() if line.startswith(f"| `{column}` |")]
    assert rows, f"{column} missing from docs/outputs.md"
    assert rows[0].split("|")[2].strip() == ATTITUDE_UNITS[column], rows[0]


@pytest.mark.parametrize("stem", [*FIGURE_CAPTIONS, *EXTRA_FIGURES])
def test_every_figure_is_documented(stem: str) -> None:
    assert any(line.startswith(f"| `{stem}.png` |") for line in DOC.splitlines()), stem
