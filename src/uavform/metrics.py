"""Measures of a run: the paper's Table 2 and the rest of SPEC §3.

Contract: :func:`compute_metrics` reads a :class:`~uavform.run.Run` and returns a JSON-ready
dict (SI units; ``None`` where a measure has no meaning, e.g. clearance with no obstacles).
The helpers return per-sample series used by the figures too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from uavform.forces import obstacle_clearance

if TYPE_CHECKING:
    from uavform.run import Run

__all__ = [
    "METRIC_DESCRIPTIONS",
    "clearance_series",
    "compute_metrics",
    "mode_windows",
    "position_errors",
    "separation_series",
    "settle_time",
    "velocity_errors",
]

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
    "obstacle_contacts": ("UAV-samples with clearance ≤ 0", "count"),
    "v_shape_fraction": ("Time in V-shape", "fraction"),
    "single_file_fraction": ("Time in single file", "fraction"),
    "single_file_windows": ("Single-file windows [t_on, t_off]", "s"),
    "mode_switches": ("Formation mode switches", "count"),
    "max_position_error": ("Maximum position tracking error", "m"),
    "max_velocity_error": ("Maximum velocity tracking error", "m/s"),
    "final_position_error_max": ("Final position error (worst UAV)", "m"),
    "position_settle_time": ("Time after which every position error < 1 m", "s"),
    "velocity_settle_time": ("Time after which every velocity error < 1 m/s", "s"),
    "steps": ("Samples K (last index)", "count"),
    "dt": ("Sample time Δt", "s"),
    "duration": ("Duration", "s"),
}


def position_errors(run: Run) -> Array:
    """``‖p_i(k) − p_i^d(k)‖``, m, shape ``(K+1, N)``."""
    return np.asarray(np.linalg.norm(run.position - run.desired_position, axis=-1))


def velocity_errors(run: Run) -> Array:
    """``‖v_i(k) − v_l(k)‖``, m/s, shape ``(K+1, N)``."""
    return np.asarray(np.linalg.norm(run.velocity - run.leader_velocity[:, None, :], axis=-1))


def separation_series(run: Run) -> Array:
    """Minimum pairwise distance ``min_{i<m} ‖p_i − p_m‖`` per sample, m, ``(K+1,)``.

    ``NaN`` everywhere when ``N = 1`` (no pairs).
    """
    n = run.count
    if n < 2:
        return np.full(run.t.shape, np.nan)
    iu = np.triu_indices(n, k=1)
    diff = run.position[:, iu[0], :] - run.position[:, iu[1], :]
    return np.asarray(np.linalg.norm(diff, axis=-1).min(axis=1))


def clearance_series(run: Run) -> Array:
    """Obstacle clearance ``min_j d_ij(k)`` per sample and UAV, m, ``(K+1, N)``.

    ``+inf`` everywhere when the scenario has no obstacles.
    """
    obs = run.scenario.obstacles
    if not obs:
        return np.full(run.position.shape[:2], np.inf)
    centers = np.array([o.center for o in obs], dtype=np.float64)
    radii = np.array([o.radius for o in obs], dtype=np.float64)
    return np.asarray(obstacle_clearance(run.position, centers, radii).min(axis=-1))


def mode_windows(t: Array, mode: NDArray[np.bool_]) -> list[list[float]]:
    """Intervals ``[t_on, t_off]`` (s) of consecutive single-file samples.

    ``t_on`` is the first sample with ``χ = 1``; ``t_off`` the first sample after it with
    ``χ = 0`` (the last sample's time if the run ends in single file). ``t``, ``mode``: ``(K+1,)``.
    """
    m = np.asarray(mode, dtype=np.int8)
    edges = np.diff(np.concatenate(([0], m, [0])))
    on = np.flatnonzero(edges == 1)
    off = np.flatnonzero(edges == -1)
    return [[float(t[a]), float(t[min(int(b), len(t) - 1)])] for a, b in zip(on, off, strict=True)]


def settle_time(t: Array, errors: Array, tol: float) -> float:
    """Earliest time after which every error stays below ``tol``, s.

    ``errors``: ``(K+1, N)``. Returns ``t[0]`` when always below, ``inf`` when never settled by
    the last sample.
    """
    above = np.flatnonzero((errors >= tol).any(axis=1))
    if above.size == 0:
        return float(t[0])
    last = int(above[-1])
    return float(t[last + 1]) if last + 1 < len(t) else float("inf")


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def compute_metrics(run: Run) -> dict[str, Any]:
    """Every measure of SPEC §3 (plus peak accel, final separation, settle times), SI units."""
    accel = np.linalg.norm(run.command, axis=-1)
    speed = np.linalg.norm(run.velocity, axis=-1)
    sep = separation_series(run)
    clear = clearance_series(run)
    pos_err, vel_err = position_errors(run), velocity_errors(run)
    sf = float(np.mean(run.mode))
    sc = run.scenario
    return {
        "mean_control_accel": float(accel.mean()),
        "peak_control_accel": float(accel.max()),
        "speed_min": float(speed.min()),
        "speed_max": float(speed.max()),
        "initial_min_separation": _finite_or_none(float(sep[0])),
        "min_separation": _finite_or_none(float(np.min(sep))),
        "final_min_separation": _finite_or_none(float(sep[-1])),
        "min_obstacle_clearance": _finite_or_none(float(clear.min())),
        "obstacle_contacts": int(np.count_nonzero(clear <= 0.0)),
        "v_shape_fraction": 1.0 - sf,
        "single_file_fraction": sf,
        "single_file_windows": mode_windows(run.t, run.mode),
        "mode_switches": int(np.count_nonzero(np.diff(run.mode.astype(np.int8)))),
        "max_position_error": float(pos_err.max()),
        "max_velocity_error": float(vel_err.max()),
        "final_position_error_max": float(pos_err[-1].max()),
        "position_settle_time": _finite_or_none(settle_time(run.t, pos_err, 1.0)),
        "velocity_settle_time": _finite_or_none(settle_time(run.t, vel_err, 1.0)),
        "steps": sc.steps,
        "dt": sc.simulation.dt,
        "duration": sc.simulation.duration,
    }
