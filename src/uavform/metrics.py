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
from uavform.geometry import min_pair_distance

if TYPE_CHECKING:
    from uavform.run import Run

__all__ = [
    "METRIC_DESCRIPTIONS",
    "MetricsAccumulator",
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
    return min_pair_distance(run.position)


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


class MetricsAccumulator:
    """The measures of a batch, accumulated chunk by chunk as samples arrive.

    One implementation serves both a recorded run (one chunk holding every sample) and the
    engine's on-the-fly metrics (one chunk per sample), so a run that records nothing still
    gets measures computed from every sample. ``dt`` ``(B,)`` s; ``steps_each`` ``(B,)`` the
    last sample index ``K_b`` of each member; ``uav_mask`` ``(B, N)`` marks real UAVs.
    """

    def __init__(
        self, dt: Array, steps_each: NDArray[np.int64], uav_mask: NDArray[np.bool_]
    ) -> None:
        b = len(dt)
        self.dt, self.steps_each, self.uav_mask = dt, steps_each, uav_mask
        self.count = uav_mask.sum(axis=1)
        self.accel_sum = np.zeros(b)
        self.accel_max = np.full(b, -np.inf)
        self.speed_min = np.full(b, np.inf)
        self.speed_max = np.full(b, -np.inf)
        self.sep = {"first": np.full(b, np.nan), "min": np.full(b, np.inf),
                    "last": np.full(b, np.nan)}  # fmt: skip
        self.clear_min = np.full(b, np.inf)
        self.contacts = np.zeros(b, dtype=np.int64)
        self.single_file = np.zeros(b, dtype=np.int64)
        self.switches = np.zeros(b, dtype=np.int64)
        self.prev_mode = np.zeros(b, dtype=bool)
        self.window_on: list[int | None] = [None] * b
        self.windows: list[list[list[float]]] = [[] for _ in range(b)]
        self.pos_max = np.full(b, -np.inf)
        self.vel_max = np.full(b, -np.inf)
        self.pos_final = np.full(b, np.nan)
        self.pos_last_above = np.full(b, -1, dtype=np.int64)
        self.vel_last_above = np.full(b, -1, dtype=np.int64)

    def update(
        self,
        k0: int,
        accel: Array,
        speed: Array,
        pos_err: Array,
        vel_err: Array,
        mode: NDArray[np.bool_],
        min_sep: Array,
        clearance: Array,
    ) -> None:
        """Add samples ``k0 … k0+T−1``.

        ``accel`` (‖u‖, m/s²), ``speed`` (m/s), ``pos_err`` (m), ``vel_err`` (m/s),
        ``clearance`` (m, ``+inf`` without obstacles): ``(T, B, N)``; ``mode`` (χ) and
        ``min_sep`` (m, ``NaN`` for fewer than two UAVs): ``(T, B)``. Samples past a member's
        ``K_b`` and padding UAVs are ignored.
        """
        t_len = mode.shape[0]
        k = k0 + np.arange(t_len)
        live = k[:, None] <= self.steps_each[None, :]  # (T, B)
        real = live[:, :, None] & self.uav_mask[None, :, :]  # (T, B, N)

        def red(x: Array, fill: float, how: str) -> Array:
            return np.asarray(getattr(np, how)(np.where(real, x, fill), axis=(0, 2)))

        self.accel_sum += red(accel, 0.0, "sum")
        self.accel_max = np.maximum(self.accel_max, red(accel, -np.inf, "max"))
        self.speed_min = np.minimum(self.speed_min, red(speed, np.inf, "min"))
        self.speed_max = np.maximum(self.speed_max, red(speed, -np.inf, "max"))
        self.pos_max = np.maximum(self.pos_max, red(pos_err, -np.inf, "max"))
        self.vel_max = np.maximum(self.vel_max, red(vel_err, -np.inf, "max"))
        self.clear_min = np.minimum(self.clear_min, red(clearance, np.inf, "min"))
        self.contacts += np.count_nonzero(real & (clearance <= 0.0), axis=(0, 2))
        for last, err in ((self.pos_last_above, pos_err), (self.vel_last_above, vel_err)):
            above = (real & (err >= 1.0)).any(axis=2)  # (T, B)
            idx = np.where(above, k[:, None], -1).max(axis=0)
            np.maximum(last, idx, out=last)
        if k0 == 0:
            self.sep["first"] = min_sep[0].copy()
        self.sep["min"] = np.fmin(self.sep["min"], np.where(live, min_sep, np.inf).min(axis=0))
        ending = np.flatnonzero((self.steps_each >= k0) & (self.steps_each < k0 + t_len))
        for b in ending:  # members whose last sample is in this chunk
            row = int(self.steps_each[b]) - k0
            self.sep["last"][b] = min_sep[row, b]
            self.pos_final[b] = pos_err[row, b][self.uav_mask[b]].max()
        self._modes(k, np.where(live, mode, False), live)

    def _modes(
        self, k: NDArray[np.int64], mode: NDArray[np.bool_], live: NDArray[np.bool_]
    ) -> None:
        """Mode share, switches and single-file windows; ``mode``, ``live``: ``(T, B)``."""
        if k[0] == 0:  # the first sample has no predecessor: starting in single file is no switch
            self.prev_mode = mode[0].copy()
            for b in np.flatnonzero(mode[0]):
                self.window_on[b] = 0
        self.single_file += np.count_nonzero(mode, axis=0)
        prev = np.concatenate((self.prev_mode[None, :], mode))
        changed = (prev[1:] != prev[:-1]) & live
        self.switches += np.count_nonzero(changed, axis=0)
        for row, b in zip(*np.nonzero(changed), strict=True):  # rare: loop over edges only
            kk, dt = int(k[row]), float(self.dt[b])
            if mode[row, b]:
                self.window_on[b] = kk
            else:
                on = self.window_on[b]
                self.windows[b].append([on * dt, kk * dt])
                self.window_on[b] = None
        self.prev_mode = mode[-1].copy()

    def result(self, b: int) -> dict[str, Any]:
        """The measures of member ``b`` once its last sample ``K_b`` has been added."""
        kb, dt = int(self.steps_each[b]), float(self.dt[b])
        windows = [list(w) for w in self.windows[b]]
        if self.window_on[b] is not None:
            windows.append([self.window_on[b] * dt, kb * dt])  # type: ignore[operator]
        sf = self.single_file[b] / (kb + 1)

        def settle(last: int) -> float | None:
            return 0.0 if last < 0 else ((last + 1) * dt if last < kb else None)

        return {
            "mean_control_accel": float(self.accel_sum[b] / ((kb + 1) * self.count[b])),
            "peak_control_accel": float(self.accel_max[b]),
            "speed_min": float(self.speed_min[b]),
            "speed_max": float(self.speed_max[b]),
            "initial_min_separation": _finite_or_none(float(self.sep["first"][b])),
            "min_separation": _finite_or_none(float(self.sep["min"][b])),
            "final_min_separation": _finite_or_none(float(self.sep["last"][b])),
            "min_obstacle_clearance": _finite_or_none(float(self.clear_min[b])),
            "obstacle_contacts": int(self.contacts[b]),
            "v_shape_fraction": float(1.0 - sf),
            "single_file_fraction": float(sf),
            "single_file_windows": windows,
            "mode_switches": int(self.switches[b]),
            "max_position_error": float(self.pos_max[b]),
            "max_velocity_error": float(self.vel_max[b]),
            "final_position_error_max": float(self.pos_final[b]),
            "position_settle_time": settle(int(self.pos_last_above[b])),
            "velocity_settle_time": settle(int(self.vel_last_above[b])),
            "steps": kb,
            "dt": dt,
            "duration": kb * dt,
        }


def compute_metrics(run: Run) -> dict[str, Any]:
    """Every measure of SPEC §3 (plus peak accel, final separation, settle times), SI units.

    Computed from the recorded samples, which must be every sample ``k = 0 … K``.
    """
    sc = run.scenario
    if len(run.t) != sc.steps + 1:
        raise ValueError("compute_metrics needs every sample; this run recorded fewer")
    acc = MetricsAccumulator(
        np.array([sc.simulation.dt]),
        np.array([sc.steps], dtype=np.int64),
        np.ones((1, run.count), dtype=bool),
    )
    acc.update(
        0,
        np.linalg.norm(run.command, axis=-1)[:, None],
        np.linalg.norm(run.velocity, axis=-1)[:, None],
        position_errors(run)[:, None],
        velocity_errors(run)[:, None],
        run.mode[:, None],
        separation_series(run)[:, None],
        clearance_series(run)[:, None],
    )
    out = acc.result(0)
    out["duration"] = sc.simulation.duration
    return out
