"""The figure of a vehicle with an attitude: tilt and thrust against the airframe's limits.

Contract: :func:`plot_vehicle` draws two stacked time panels (s on x) from ``run.attitude`` and
``run.thrust`` — the tilt of each UAV's thrust axis from the vertical (deg) with the
``tilt_max`` line, and the collective thrust per unit mass (m/s²) with the ``thrust_max``
line and the hover line ``g`` — under a title naming the vehicle model and its airframe
(``[vehicle] model`` and ``params``). :func:`vehicle_limits` gives the two limit lines. Like
:mod:`uavform.figures.plots` it takes ``ax=None``, never touches pyplot and returns its Axes.
``save_figures`` adds it as ``vehicle.png`` for a run that has an attitude (docs/outputs.md,
"figures/"; docs/vehicles.md for the models and their limits).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from uavform.config.scenario import Scenario
from uavform.figures import style as ps
from uavform.model.airframe import GRAVITY
from uavform.results.run import Run

__all__ = ["plot_vehicle", "vehicle_limits"]

_LIMIT_COLOR = "#d62828"
_HOVER_COLOR = "#555555"


def vehicle_limits(scenario: Scenario) -> tuple[float, float]:
    """``(thrust_max, tilt_max)``: the thrust per unit mass (m/s²) and the tilt (rad) the
    figure draws as limits for ``scenario``'s ``[vehicle]``, its resolved numbers
    (:meth:`~uavform.config.vehicle_options.VehicleOptions.resolved`: the scenario's own, else
    the airframe's — every rotor at full speed, and ``acos(g / thrust_max)``, the largest tilt
    at which full thrust still holds altitude). The thrust-limited model's thrust and tilt
    stay within them; the multirotor's reference is held within them, and its body follows
    through its attitude loop and may overshoot the tilt (docs/vehicles.md, "Multirotor").
    Raises ``ValueError`` for the point mass.
    """
    vehicle = scenario.vehicle
    if vehicle.point_mass:
        raise ValueError("the point mass has no thrust or tilt limit")
    resolved = vehicle.resolved(scenario.simulation.dt)
    return resolved.thrust_max, resolved.tilt_max


def _top(values: np.ndarray, limit: float) -> float:
    """An upper y limit that shows both the curves and the limit line."""
    peak = float(np.nanmax(values)) if np.isfinite(values).any() else 0.0
    return max(peak, limit) * 1.12


def plot_vehicle(run: Run, ax: Sequence[Axes] | None = None) -> list[Axes]:
    """Tilt (deg) and thrust per unit mass (m/s²) of every UAV against time (s), with the
    limits of :func:`vehicle_limits` and the hover thrust ``g`` (see the module docstring).

    ``run.attitude`` ``(K+1, N, 3)`` rad and ``run.thrust`` ``(K+1, N)`` m/s² are drawn;
    ``ax``: two Axes (else a new Figure is made). Returns the two Axes. Raises
    ``ValueError`` for a run without an attitude (the point mass).
    """
    tilt_rad, thrust = run.tilt, run.thrust
    if tilt_rad is None or thrust is None:
        raise ValueError("the run has no attitude (its [vehicle] is the point mass)")
    if ax is None:
        fig = Figure(figsize=(11.0, 8.0), layout="constrained")
        axes = list(fig.subplots(2, 1, sharex=True))
    else:
        axes = list(ax)
    thrust_max, tilt_max = vehicle_limits(run.scenario)
    multirotor = run.scenario.vehicle.model == "multirotor"
    tilt = np.degrees(tilt_rad)
    colors = ps.uav_colors(run.count)
    for n, (a, values) in enumerate(((axes[0], tilt), (axes[1], thrust))):
        ps.shade_single_file(a, run, label=n == 0)
        for i in ps.drawn_uavs(run.count):
            a.plot(run.t, values[:, i], color=colors[i], lw=1.1, label=ps.uav_label(i))

    a0, a1 = axes
    limit_deg = math.degrees(tilt_max)
    what = "limit of the reference" if multirotor else "limit"
    a0.axhline(limit_deg, color=_LIMIT_COLOR, ls="--", lw=1.4,
               label=f"tilt_max = {limit_deg:.1f}° ({what})")  # fmt: skip
    a0.set_ylim(0.0, _top(tilt, limit_deg))
    ps.finish_time_axes(a0, run, "tilt from the vertical (deg)",
                        f"Tilt of each UAV's thrust axis, acos(cos φ cos θ) "
                        f"(max {np.nanmax(tilt):.1f}°){ps.drawn_note(run.count)}")  # fmt: skip

    a1.axhline(thrust_max, color=_LIMIT_COLOR, ls="--", lw=1.4,
               label=f"thrust_max = {thrust_max:.2f} m/s² ({what})")  # fmt: skip
    a1.axhline(GRAVITY, color=_HOVER_COLOR, ls=":", lw=1.4,
               label=f"hover: g = {GRAVITY:.2f} m/s²")  # fmt: skip
    a1.set_ylim(0.0, _top(thrust, thrust_max))
    ps.finish_time_axes(a1, run, "thrust per unit mass T/m (m/s²)",
                        f"Collective thrust per unit mass (range {np.nanmin(thrust):.2f}–"
                        f"{np.nanmax(thrust):.2f} m/s²)")  # fmt: skip
    a0.set_xlabel("")  # the panels share the time axis: one label, under the lower one

    vehicle = run.scenario.vehicle
    frame = Path(vehicle.params).name  # a parameter file: its name, not its whole path
    a0.figure.suptitle(f"{run.scenario.name}: {vehicle.model} vehicle, airframe {frame} — "
                       "tilt and thrust against their limits")  # fmt: skip
    return axes
