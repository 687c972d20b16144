"""Sweeps and Monte Carlo studies: a sweep file expanded into runs, run on local processes or
a Dask cluster, every result kept in an SQLite database that survives a kill, and a report.

Data flow: :mod:`~uavform.sweep.spec` (validated file → runs, with
:mod:`~uavform.sweep.distributions`, :mod:`~uavform.sweep.routes` and
:mod:`~uavform.sweep.generators`) →
:mod:`~uavform.sweep.runner` (batches to an engine of :mod:`~uavform.sweep.engines`, results to
:mod:`~uavform.sweep.store`) → :mod:`~uavform.sweep.report` (with
:mod:`~uavform.sweep.criteria` and :mod:`~uavform.sweep.figures`). The commands are in
:mod:`~uavform.cli.sweep`. Importing the package does no work.
"""

from uavform.sweep.criteria import CRITERIA, judge, wilson
from uavform.sweep.runner import SweepResult, run_sweep
from uavform.sweep.spec import RunSpec, SweepPlan, load_sweep
from uavform.sweep.store import SweepStore, read_runs, read_sweep

__all__ = [
    "CRITERIA",
    "RunSpec",
    "SweepPlan",
    "SweepResult",
    "SweepStore",
    "judge",
    "load_sweep",
    "read_runs",
    "read_sweep",
    "run_sweep",
    "wilson",
]
