"""Measures of a run: the paper's Table 2 and the rest of docs/outputs.md.

Contract: :data:`METRIC_DESCRIPTIONS` names every key of ``metrics.json`` with its unit;
:func:`compute_metrics` reads a recorded :class:`~uavform.results.run.Run` and returns the
JSON-ready dict (SI units; ``None`` where a measure has no meaning, e.g. clearance with no
obstacles). The series are :mod:`uavform.results.series`, the accumulation
:mod:`uavform.results.accumulator`.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from uavform.model.forces import tracking_term
from uavform.model.routes import Routes
from uavform.model.thrust import tilt_angle
from uavform.results.accumulator import MetricsAccumulator, UavReducer, close_pairs
from uavform.results.route_measures import centre_on_route
from uavform.results.series import (
    clearance_series,
    desired_velocity,
    position_errors,
    separation_series,
    velocity_errors,
)
from uavform.results.vehicle_measures import vehicle_metrics

if TYPE_CHECKING:
    from uavform.results.run import Run

__all__ = ["METRIC_DESCRIPTIONS", "compute_metrics"]

Array = NDArray[np.float64]

#: Human-readable name and unit of each metric in ``metrics.json``.
METRIC_DESCRIPTIONS: dict[str, tuple[str, str]] = {
    "mean_control_accel": ("Mean control acceleration ‖u‖", "m/s²"),
    "peak_control_accel": ("Peak control acceleration ‖u‖", "m/s²"),
    "speed_min": ("Minimum UAV speed", "m/s"),
    "speed_max": ("Maximum UAV speed", "m/s"),
    "initial_min_separation": ("Initial minimum inter-UAV distance", "m"),
    "min_separation": ("Minimum inter-UAV distance", "m"),
    "final_min_separation": ("Final minimum inter-UAV distance", "m"),
    "min_obstacle_clearance": ("Minimum obstacle surface distance", "m"),
    "separation_violations": ("UAV pair-samples closer than d_col", "count"),
    "obstacle_contacts": ("UAV-samples with clearance ≤ 0", "count"),
    "v_shape_fraction": ("Time in V-shape", "fraction"),
    "single_file_fraction": ("Time in single file", "fraction"),
    "single_file_windows": ("Single-file windows [t_on, t_off]", "s"),
    "mode_switches": ("Formation mode switches", "count"),
    "chattering_switches": ("Mode switches < 0.5 s after the previous one", "count"),
    "recovery_times": ("Per window: end → every position error stays < 1 m", "s"),
    "recovery_time_max": ("Longest recovery after a single-file window", "s"),
    "stalls": ("Stalls: ≥ 0.5 s with ‖u‖ ≤ 0.1‖F_track‖ and error ≥ 1 m", "count"),
    "max_position_error": ("Maximum position tracking error", "m"),
    "max_velocity_error": ("Maximum velocity tracking error", "m/s"),
    "final_position_error_max": ("Final position error (worst UAV)", "m"),
    "position_settle_time": ("Time after which every position error < 1 m", "s"),
    "velocity_settle_time": ("Time after which every velocity error < 1 m/s", "s"),
    "steps": ("Samples K (last index)", "count"),
    "dt": ("Sample time Δt", "s"),
    "duration": ("Duration", "s"),
}


def compute_metrics(run: Run) -> dict[str, Any]:
    """Every measure of docs/outputs.md (plus peak accel, final separation, settle times), SI units.

    Computed from the recorded samples, which must be every sample ``k = 0 … K``.
    """
    sc = run.scenario
    if len(run.t) != sc.steps + 1:
        raise ValueError("compute_metrics needs every sample; this run recorded fewer")
    dt = np.array([sc.simulation.dt])
    mask = np.ones((1, run.count), dtype=bool)
    path = sc.leader.path
    if path is not None and run.progress is None:
        raise ValueError("compute_metrics needs the leader's progress along the route")
    routes = None if path is None else path.batch
    acc = MetricsAccumulator(dt, np.array([sc.steps], dtype=np.int64), mask, routes)
    ctl = sc.control
    tracking = tracking_term(
        run.position, run.velocity, run.desired_position, desired_velocity(run),
        np.full(len(run.t), ctl.kp), np.full(len(run.t), ctl.kv),
    )  # fmt: skip
    d_col = np.full(len(run.t), ctl.d_col)
    sep = separation_series(run)
    close = np.where(
        sep < ctl.d_col, close_pairs(run.position, d_col, mask.repeat(len(run.t), 0)), 0
    )
    measures = UavReducer(dt, mask).reduce(
        np.linalg.norm(run.command, axis=-1)[:, None],
        np.linalg.norm(tracking, axis=-1)[:, None],
        np.linalg.norm(run.velocity, axis=-1)[:, None],
        position_errors(run)[:, None],
        velocity_errors(run)[:, None],
        clearance_series(run)[:, None],
        sep[:, None],
        close[:, None],
        run.mode[:, None],
    )
    if path is not None and run.progress is not None:
        k = len(run.t)
        sigma, cross = centre_on_route(
            Routes.stack([path] * k), run.position.mean(axis=1), run.progress,
            np.full(k, sc.detection.range),
        )  # fmt: skip
        measures = dataclasses.replace(measures, cross_track=cross[:, None],
                                       centre_progress=sigma[:, None])  # fmt: skip
    acc.update(0, measures)
    out = acc.result(0)
    out["duration"] = sc.simulation.duration
    if run.attitude is not None and run.thrust is not None:
        limit = sc.vehicle.resolved(sc.simulation.dt).thrust_max
        out.update(vehicle_metrics(tilt_angle(run.attitude), run.thrust, limit))
    return out
