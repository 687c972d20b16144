"""Measure the consensus controller of examples/custom_controller.py against the paper's.

Runs every built-in scenario but ``swarm`` (1,000 UAVs: the consensus law's ``(N, N)`` pair
arrays on the numpy path would take many minutes) and examples/disturbed.toml, with the paper's
controller (``uavform.simulate(sc)``), ``ConsensusController()`` and
``ConsensusController(switching=False)``, and prints a Markdown table of measures from each
run's metrics (SI units). docs/extending.md shows its output.

    PYTHONPATH=src python examples/compare_custom.py            # 21 s (docs/extending.md)
    PYTHONPATH=src python examples/compare_custom.py --scenarios paper,head-on
    PYTHONPATH=src python examples/compare_custom.py --duration 2   # a quick look: 2 s each
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import uavform

HERE = Path(__file__).resolve().parent
SCENARIOS = (
    "paper",
    "narrow-passage",
    "separated-obstacles",
    "long-passage",
    "head-on",
    "open-field",
    str(HERE / "disturbed.toml"),
)


def load_example() -> Any:
    """The module examples/custom_controller.py (not a package: loaded by path)."""
    spec = importlib.util.spec_from_file_location(
        "custom_controller", HERE / "custom_controller.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def single_file_time(metrics: dict[str, Any]) -> float:
    """Seconds in single file: the sum of the ``single_file_windows`` ``[t_on, t_off]``."""
    return float(sum(off - on for on, off in metrics["single_file_windows"]))


def row(scenario: str, controller: str, run: uavform.Run) -> str:
    """One Markdown table row of the measures of ``run``."""
    m = run.metrics()
    clearance = m["min_obstacle_clearance"]

    def num(x: float | None, digits: int = 2) -> str:
        return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"

    cells = [
        scenario,
        controller,
        num(m["min_separation"]),
        num(clearance),
        str(m["obstacle_contacts"]),
        str(m["separation_violations"]),
        num(m["mean_control_accel"]),
        num(m["peak_control_accel"], 0),
        num(m["max_position_error"]),
        num(single_file_time(m)),
        str(m["stalls"]),
        f"{m['speed_min']:.2f}–{m['speed_max']:.2f}",
    ]
    return "| " + " | ".join(cells) + " |"


HEADER = (
    "| scenario | controller | min separation (m) | min clearance (m) | contacts | "
    "pair-samples < d_col | mean ‖u‖ (m/s²) | peak ‖u‖ (m/s²) | max position error (m) | "
    "single file (s) | stalls | speed range (m/s) |\n" + "|---" * 12 + "|"
)


def main(argv: list[str] | None = None) -> int:
    """Print the table for ``--scenarios`` (default: all of :data:`SCENARIOS`)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument(
        "--duration", type=float, default=None, help="s of flight per scenario (default: its own)"
    )
    args = parser.parse_args(argv)
    example = load_example()
    controllers: dict[str, Callable[[], uavform.Controller | None]] = {
        "paper": lambda: None,
        "consensus": lambda: example.ConsensusController(),
        "consensus, no switching": lambda: example.ConsensusController(switching=False),
    }
    print(HEADER)
    for name in args.scenarios.split(","):
        scenario = uavform.load_scenario(name)
        if args.duration is not None:
            scenario = scenario.with_overrides({"simulation.duration": args.duration})
        for label, make in controllers.items():
            run = uavform.simulate(scenario, controller=make())
            print(row(scenario.name, label, run), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
