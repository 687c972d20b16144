"""``figures/vehicle.png`` (:mod:`uavform.figures.vehicle`): tilt and thrust against the limits,
drawn for a run whose vehicle has an attitude and only for such a run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from PIL import Image

import uavform
from uavform import Run
from uavform.figures.vehicle import plot_vehicle, vehicle_limits
from uavform.figures.workers import figure_stems
from uavform.model.airframe import GRAVITY
from uavform.output.folder import rewrite_outputs, write_run_folder

THRUST_LIMITED = {"simulation.duration": 4.0, "vehicle.model": "thrust-limited"}
#: Limits of its own, well inside px4-quadx's (20 m/s², 60.6°), that the run presses against.
OWN_LIMITS = {**THRUST_LIMITED, "vehicle.thrust_max": 15.0, "vehicle.tilt_max": 40.0}


@pytest.fixture(scope="module")
def runs() -> dict[str, Run]:
    """4 s of the paper (into the first single-file window) for each vehicle; 2 s of the
    point mass."""
    sim = uavform.simulate
    return {
        "thrust-limited": sim(uavform.load_scenario("paper", THRUST_LIMITED)),
        "own-limits": sim(uavform.load_scenario("paper", OWN_LIMITS)),
        "point-mass": sim(uavform.load_scenario("paper", {"simulation.duration": 2.0})),
    }


def _line(ax: Axes, prefix: str) -> Line2D:
    """The one line of ``ax`` whose label starts with ``prefix``."""
    lines = [x for x in ax.get_lines() if str(x.get_label()).startswith(prefix)]
    assert len(lines) == 1, [x.get_label() for x in ax.get_lines()]
    return lines[0]


@pytest.mark.parametrize("name", ["thrust-limited", "own-limits"])
def test_the_limit_lines_are_at_the_resolved_limits(runs: dict[str, Run], name: str) -> None:
    run = runs[name]
    resolved = run.scenario.vehicle.resolved(run.scenario.simulation.dt)
    assert vehicle_limits(run.scenario) == (resolved.thrust_max, resolved.tilt_max)
    tilt_ax, thrust_ax = plot_vehicle(run)
    tilt_line = _line(tilt_ax, "tilt_max")
    assert np.asarray(tilt_line.get_ydata()) == pytest.approx(math.degrees(resolved.tilt_max))
    thrust_line = _line(thrust_ax, "thrust_max")
    assert np.asarray(thrust_line.get_ydata()) == pytest.approx(resolved.thrust_max)
    hover = _line(thrust_ax, "hover")
    assert np.asarray(hover.get_ydata()) == pytest.approx(GRAVITY)
    if name == "own-limits":  # the scenario's own numbers, not the airframe's
        assert (resolved.thrust_max, math.degrees(resolved.tilt_max)) == pytest.approx((15, 40))
        assert tilt_line.get_label() == "tilt_max = 40.0° (limit)"
    # the curves are the run's, in deg and m/s², and stay within the lines they are drawn with
    assert run.tilt is not None and run.thrust is not None
    for i in range(run.count):
        assert _line(tilt_ax, f"UAV {i}").get_ydata() == pytest.approx(np.degrees(run.tilt[:, i]))
        assert _line(thrust_ax, f"UAV {i}").get_ydata() == pytest.approx(run.thrust[:, i])
    assert np.degrees(run.tilt).max() <= math.degrees(resolved.tilt_max) + 1e-6
    assert run.thrust.max() <= resolved.thrust_max + 1e-6
    assert np.degrees(run.tilt).max() > 0.9 * math.degrees(resolved.tilt_max)  # close to it
    assert tilt_ax.get_ylim()[1] > math.degrees(resolved.tilt_max)  # the lines are in view
    assert thrust_ax.get_ylim()[1] > resolved.thrust_max


def test_the_figure_is_labelled(runs: dict[str, Run]) -> None:
    tilt_ax, thrust_ax = plot_vehicle(runs["thrust-limited"])
    fig = tilt_ax.figure
    assert isinstance(fig, Figure)
    title = fig.get_suptitle()
    assert "thrust-limited" in title and "px4-quadx" in title
    assert "(deg)" in tilt_ax.get_ylabel() and "(m/s²)" in thrust_ax.get_ylabel()
    assert thrust_ax.get_xlabel() == "time t (s)"
    for ax in (tilt_ax, thrust_ax):
        legend = ax.get_legend()
        assert legend is not None
        texts = [t.get_text() for t in legend.get_texts()]
        assert [f"UAV {i}" for i in range(5)] == [t for t in texts if t.startswith("UAV")]
    assert "hover: g = 9.81 m/s²" in texts  # the thrust panel's legend


def test_into_given_axes(runs: dict[str, Run]) -> None:
    fig = Figure()
    given = list(fig.subplots(2, 1))
    assert plot_vehicle(runs["thrust-limited"], given) == given


def test_the_point_mass_has_no_vehicle_figure(runs: dict[str, Run]) -> None:
    run = runs["point-mass"]
    assert run.attitude is None and run.thrust is None
    assert "vehicle" not in figure_stems(run)
    with pytest.raises(ValueError, match="no attitude"):
        plot_vehicle(run)
    with pytest.raises(ValueError, match="point mass"):
        vehicle_limits(run.scenario)
    assert figure_stems(runs["thrust-limited"])[-1] == "vehicle"


def test_a_multirotor_run_draws_its_airframe_limits() -> None:
    """One second of RotorPy quadrotors (the multirotor is slow): the airframe's full thrust
    and the tilt at which it still holds altitude, the limits of its reference."""
    sc = uavform.load_scenario("paper", {"simulation.duration": 1.0, "vehicle.model": "multirotor"})
    run = uavform.simulate(sc)
    frame = sc.vehicle.resolved(sc.simulation.dt).airframe
    assert vehicle_limits(sc) == pytest.approx((frame.thrust_max, frame.tilt_max))
    tilt_ax, thrust_ax = plot_vehicle(run)
    thrust_line = _line(thrust_ax, "thrust_max")
    assert np.asarray(thrust_line.get_ydata()) == pytest.approx(frame.thrust_max)
    tilt_line = _line(tilt_ax, "tilt_max")
    assert np.asarray(tilt_line.get_ydata()) == pytest.approx(math.degrees(frame.tilt_max))
    assert "limit of the reference" in str(tilt_line.get_label())
    assert "limit of the reference" in str(thrust_line.get_label())
    fig = tilt_ax.figure
    assert isinstance(fig, Figure) and "multirotor" in fig.get_suptitle()


def test_the_run_folder_has_vehicle_png_only_when_it_should(
    runs: dict[str, Run], tmp_path: Path
) -> None:
    tl = write_run_folder(runs["thrust-limited"], tmp_path / "tl", replay=False)
    png = tl / "figures" / "vehicle.png"
    with Image.open(png) as im:
        assert im.size[0] > 1000 and im.size[1] > 700
    assert "![Vehicle: tilt and thrust against their limits](figures/vehicle.png)" in (
        tl / "report.md"
    ).read_text(encoding="utf-8")
    # redrawn from the saved folder (`uavform report`): the attitude is read back from Parquet
    png.unlink()
    rewrite_outputs(tl)
    assert png.is_file()

    pm = write_run_folder(runs["point-mass"], tmp_path / "pm", replay=False)
    assert not (pm / "figures" / "vehicle.png").exists()
    assert (pm / "figures" / "speed.png").is_file()
    assert "vehicle.png" not in (pm / "report.md").read_text(encoding="utf-8")
