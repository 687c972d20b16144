"""The figure of a disturbed run: what the controllers saw against what was true.

Contract: :func:`plot_disturbances` draws four stacked time panels (s on x) from
``run.disturbance`` — true and perceived minimum separation (m), the error of each UAV's view
of its own position (m), the wind acceleration (m/s²), and command against applied
acceleration (m/s²) — with the failure time marked. Like :mod:`uavform.figures.plots` it takes
``ax=None``, never touches pyplot and returns its Axes. ``save_figures`` adds it as
``disturbances.png`` for a run that has the trace.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from uavform.figures import style as ps
from uavform.model.geometry import min_pair_distance
from uavform.results.run import Run

__all__ = ["plot_disturbances"]


def _failure_line(ax: Axes, run: Run) -> None:
    fail = run.scenario.disturbances.failure if run.scenario.disturbances else None
    if fail is None or run.disturbance is None or not run.disturbance.failed.any():
        return
    t_f = float(run.t[np.flatnonzero(run.disturbance.failed.any(axis=1))[0]])
    ax.axvline(t_f, color="#6a040f", ls="-.", lw=1.3, label=f"UAV {fail.uav} fails ({fail.mode})")


def plot_disturbances(run: Run, ax: Sequence[Axes] | None = None) -> list[Axes]:
    """Four panels of the disturbance trace (see the module docstring); ``ax``: four Axes.

    Raises ``ValueError`` for a run without ``run.disturbance``.
    """
    trace = run.disturbance
    if trace is None:
        raise ValueError("the run has no disturbance trace (its scenario has no [disturbances])")
    if ax is None:
        fig = Figure(figsize=(11.0, 13.0), layout="constrained")
        axes = list(fig.subplots(4, 1, sharex=True))
    else:
        axes = list(ax)
    colors = ps.uav_colors(run.count)
    removed = trace.failed if _removing(run) else np.zeros_like(trace.failed)
    true_sep = min_pair_distance(run.position, ~removed)

    a0 = axes[0]
    ps.shade_single_file(a0, run)
    if run.count < 2:
        a0.text(0.5, 0.5, "a single UAV: no inter-UAV distance", transform=a0.transAxes,
                ha="center", va="center")  # fmt: skip
    else:
        a0.plot(run.t, true_sep, color="#1d3557", lw=1.5, label="true")
        a0.plot(run.t, trace.perceived_separation, color="#e76f51", lw=0.9, alpha=0.85,
                label="as the controllers saw it")  # fmt: skip
    d_col = run.scenario.control.d_col
    a0.axhline(d_col, color="#d62828", ls="--", lw=1.2, label=f"d_col = {d_col:g} m")
    _failure_line(a0, run)
    ps.finish_time_axes(a0, run, "min distance (m)", "Minimum inter-UAV distance: true vs seen")

    own_err = np.linalg.norm(trace.perceived_position - run.position, axis=-1)
    wind = np.linalg.norm(trace.wind_accel, axis=-1)
    for a, values, ylabel, title in (
        (axes[1], own_err, "‖p̂_i − p_i‖ (m)", "Error of each UAV's view of its own position"),
        (axes[2], wind, "‖a_w‖ (m/s²)", "Wind (drag) acceleration c_d ‖w − v_i‖ on each UAV"),
    ):
        ps.shade_single_file(a, run, label=False)
        for i, c in enumerate(colors):
            a.plot(run.t, values[:, i], color=c, lw=1.0, label=ps.uav_label(i))
        _failure_line(a, run)
        ps.finish_time_axes(a, run, ylabel, title)

    a3 = axes[3]
    ps.shade_single_file(a3, run, label=False)
    cmd = np.linalg.norm(run.command, axis=-1)
    applied = np.linalg.norm(trace.applied_accel, axis=-1)
    for i, c in enumerate(colors):
        a3.plot(run.t, cmd[:, i], color=c, lw=0.8, ls=":", alpha=0.9)
        a3.plot(run.t, applied[:, i], color=c, lw=1.1, label=ps.uav_label(i))
    a3.plot([], [], color="#555555", ls=":", label="command ‖u_i‖")
    a3.plot([], [], color="#555555", label="applied ‖a_i‖ (lagged)")
    top = float(np.percentile(np.concatenate((cmd.ravel(), applied.ravel())), 99.5))
    a3.set_ylim(0.0, max(top, 1.0) * 1.1)
    _failure_line(a3, run)
    ps.finish_time_axes(a3, run, "acceleration (m/s²)", "Command and applied acceleration "
                        "(clipped at the 99.5th percentile)")  # fmt: skip
    return axes


def _removing(run: Run) -> bool:
    d = run.scenario.disturbances
    return d is not None and d.failure is not None and d.failure.mode == "remove"
