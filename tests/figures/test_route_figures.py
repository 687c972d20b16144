"""The route drawn by the figures, the compare figure and the animation
(:mod:`uavform.figures.route`), against the closed form of a right-angle corner.

The route ``(0, 0) → (100, 0) → (100, 100)`` at z = 20 m with a 30 m turn radius is, by hand:
the x axis up to ``(70, 0)``, a quarter circle of radius 30 m about ``(70, 30)``, then the line
x = 100 from ``(100, 30)`` on (past the last waypoint, straight on). Its length to the last
waypoint is ``70 + 15π + 70`` m.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_hex

from uavform import Run, load_scenario, simulate
from uavform.compare.figures import plot_compare_trajectories
from uavform.compare.variants import VariantResult
from uavform.figures.animate import _Scene, animation_times
from uavform.figures.plots import plot_trajectories_3d, plot_trajectories_xy
from uavform.figures.route import (
    ARC_STEP,
    ROUTE_COLOR,
    flown_length,
    route_end,
    route_polyline,
)
from uavform.figures.snapshots import plot_snapshots

ROUTE = [[0.0, 0.0, 20.0], [100.0, 0.0, 20.0], [100.0, 100.0, 20.0]]
RADIUS = 30.0
CENTRE = np.array([70.0, 30.0])  # of the corner's arc
LENGTH = 140.0 + 15.0 * math.pi  # m, to the last waypoint


def _corner(duration: float) -> Run:
    overrides = {"leader.route": ROUTE, "leader.turn_radius": RADIUS, "obstacles": [],
                 "simulation.duration": duration}  # fmt: skip
    return simulate(load_scenario("paper", overrides), backend="numpy")


@pytest.fixture(scope="module")
def past() -> Run:
    """12 s at 25 m/s at most: through the corner and on past the last waypoint."""
    return _corner(12.0)


@pytest.fixture(scope="module")
def short() -> Run:
    """2.5 s at 25 m/s at most: still on the first leg."""
    return _corner(2.5)


@pytest.fixture(scope="module")
def straight() -> Run:
    return simulate(load_scenario("paper", {"simulation.duration": 2.0}), backend="numpy")


def _off_path(xy: np.ndarray) -> np.ndarray:
    """Horizontal distance m of each point ``(n, 2)`` from the corner route, by hand."""
    x, y = xy[:, 0], xy[:, 1]
    leg1 = np.hypot(np.clip(x, 0.0, 70.0) - x, y)
    in_quadrant = (x >= 70.0) & (y <= 30.0)
    arc = np.where(in_quadrant, np.abs(np.hypot(*(xy - CENTRE).T) - RADIUS), np.inf)
    leg2 = np.hypot(x - 100.0, np.maximum(30.0 - y, 0.0))  # the line x = 100, y ≥ 30
    return np.minimum(np.minimum(leg1, arc), leg2)


def _check_on_corner(xy: np.ndarray) -> None:
    """Every vertex on the route, the arc's at distance r from its centre, ≤ 2° apart."""
    assert _off_path(xy) == pytest.approx(np.zeros(len(xy)), abs=1e-9)
    on_arc = xy[(xy[:, 0] > 70.0) & (xy[:, 1] < 30.0)]
    assert np.hypot(*(on_arc - CENTRE).T) == pytest.approx(np.full(len(on_arc), RADIUS))
    near = xy[(xy[:, 0] >= 70.0 - 1e-9) & (xy[:, 1] <= 30.0 + 1e-9)]  # the arc and its ends
    angles = np.arctan2(near[:, 1] - CENTRE[1], near[:, 0] - CENTRE[0])
    assert angles[0] == pytest.approx(-math.pi / 2) and angles[-1] == pytest.approx(0.0)
    assert np.diff(angles).max() <= ARC_STEP + 1e-12 and (np.diff(angles) > 0).all()
    assert len(on_arc) >= 44  # 90° in steps of at most 2°: 44 inner vertices


def _lines(ax: Any, marker: str = "None") -> list[Any]:
    """The route's lines on ``ax`` (its colour; ``marker="D"``: the waypoints)."""
    return [ln for ln in ax.lines
            if to_hex(ln.get_color()) == ROUTE_COLOR and ln.get_marker() == marker]  # fmt: skip


# -- the polyline -------------------------------------------------------------------------------
def test_polyline_follows_the_corner_and_ends_where_the_leader_is(past: Run) -> None:
    line = route_polyline(past.scenario, past.leader_position)
    assert line is not None
    _check_on_corner(line[:, :2])
    assert line[:, 2] == pytest.approx(np.full(len(line), 20.0))
    assert line[0] == pytest.approx(ROUTE[0])
    # past the last waypoint (y = 100) on the run-out, where the engine put the leader
    assert line[-1, 1] > 150.0
    assert line[-1] == pytest.approx(past.leader_position[-1], abs=1e-3)


def test_a_run_that_stops_short_draws_the_route_to_its_last_waypoint(short: Run) -> None:
    assert short.leader_position[-1, 0] < 70.0  # still on the first leg
    line = route_polyline(short.scenario, short.leader_position)
    assert line is not None
    _check_on_corner(line[:, :2])
    assert line[-1] == pytest.approx(ROUTE[-1], abs=1e-9)
    length = np.linalg.norm(np.diff(line, axis=0), axis=1).sum()
    sag = 45 * RADIUS * ARC_STEP**3 / 24  # each chord of the arc is short of it by rθ³/24
    assert LENGTH - sag - 1e-9 <= length <= LENGTH


def test_straight_stretches_get_vertices_every_step(short: Run) -> None:
    line = route_polyline(short.scenario, short.leader_position, step=4.0)
    assert line is not None
    _check_on_corner(line[:, :2])
    gaps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    assert gaps.max() <= 4.0 + 1e-9
    assert len(line) >= 2 * math.ceil(70.0 / 4.0) + 44


def test_route_end_counts_laps_a_projection_would_confuse() -> None:
    # a square flown round: the run-out past the last waypoint (0, 100) runs through the
    # start, so where the leader ends, (0, 0), the path is at σ = 0 and at σ = L + 100 m
    sc = load_scenario("paper", {
        "leader.route": [[0, 0, 20], [200, 0, 20], [200, 200, 20], [0, 200, 20], [0, 100, 20]],
        "leader.turn_radius": 40.0, "obstacles": []})  # fmt: skip
    path = sc.leader.path
    assert path is not None
    lap = 700.0 - 3 * 2 * 40.0 + 3 * 40.0 * math.pi / 2  # legs less the cuts, plus the arcs
    assert path.length == pytest.approx(lap)
    sigma = np.linspace(0.0, lap + 100.0, 4001)  # σ known: the leader's arc length flown
    leader = path.position(sigma)
    assert leader[-1] == pytest.approx([0.0, 0.0, 20.0]) == leader[0]  # one place, two σ
    assert route_end(path, leader) == pytest.approx(lap + 100.0, abs=1e-3)
    assert flown_length(leader[:1]) == 0.0


def test_no_route_no_polyline(straight: Run) -> None:
    assert route_polyline(straight.scenario, straight.leader_position) is None


# -- the figures -------------------------------------------------------------------------------
def test_top_view_draws_the_route_and_its_waypoints_inside_the_axes(short: Run) -> None:
    ax = plot_trajectories_xy(short)
    FigureCanvasAgg(ax.figure).draw()
    (line,) = _lines(ax)
    _check_on_corner(np.asarray(line.get_xydata()))
    (marks,) = _lines(ax, "D")
    assert np.asarray(marks.get_xydata()) == pytest.approx(np.array(ROUTE)[:, :2])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert x0 < 0.0 and x1 > 100.0 and y0 < 0.0 and y1 > 100.0  # unflown waypoints shown
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "route" in labels and "route waypoint" in labels


def test_3d_view_draws_the_route(past: Run) -> None:
    ax = plot_trajectories_3d(past)
    (line,) = _lines(ax)
    xyz = np.array(line.get_data_3d()).T
    _check_on_corner(xyz[:, :2])
    assert xyz[:, 2] == pytest.approx(np.full(len(xyz), 20.0))


def test_every_snapshot_panel_draws_the_route(past: Run) -> None:
    axes = plot_snapshots(past)
    for ax in axes:
        (line,) = _lines(ax)
        _check_on_corner(np.asarray(line.get_xydata()))
    legend = axes[0].figure.legends[0]
    assert "route" in [t.get_text() for t in legend.get_texts()]


def test_compare_figure_draws_the_route(past: Run) -> None:
    ax = plot_compare_trajectories([VariantResult("a", past, {}, 0.0)])
    (line,) = _lines(ax)
    _check_on_corner(np.asarray(line.get_xydata()))


@pytest.mark.parametrize("view", ["top", "3d"])
def test_animation_draws_the_route_once(past: Run, view: str) -> None:
    times = animation_times(past.t, 4, 2.0)
    scene = _Scene(past, view, times, follow=False)  # type: ignore[arg-type]
    (line,) = _lines(scene.ax)
    drawn = np.array(line.get_data_3d()).T if view == "3d" else np.asarray(line.get_xydata())
    _check_on_corner(drawn[:, :2])
    before = len(scene.ax.lines)
    scene.update(len(times) - 1)
    assert len(scene.ax.lines) == before  # not drawn again per frame


def test_following_3d_animation_cuts_the_route_to_its_window(past: Run) -> None:
    times = animation_times(past.t, 4, 2.0)
    scene = _Scene(past, "3d", times, follow=True)
    (line,) = _lines(scene.ax)
    for f in (0, len(times) // 2, len(times) - 1):
        scene.update(f)
        xyz = np.array(line.get_data_3d(), dtype=float).T
        shown = xyz[np.isfinite(xyz).all(axis=1)]
        mid = scene.centre[scene.k[f]]
        assert len(shown) >= 2
        assert (np.abs(shown[:, :2] - mid) <= scene.half + 1e-9).all()
        assert _off_path(shown[:, :2]) == pytest.approx(np.zeros(len(shown)), abs=1e-9)


# -- no route ----------------------------------------------------------------------------------
def test_without_a_route_no_figure_draws_one(straight: Run) -> None:
    axes = [plot_trajectories_xy(straight), plot_trajectories_3d(straight),
            *plot_snapshots(straight),
            plot_compare_trajectories([VariantResult("a", straight, {}, 0.0)])]  # fmt: skip
    times = animation_times(straight.t, 4, 2.0)
    axes += [_Scene(straight, v, times, follow=f).ax for v in ("top", "3d") for f in (True, False)]
    for ax in axes:
        assert _lines(ax) == [] and _lines(ax, "D") == []
    legend = axes[0].get_legend()
    assert not any("route" in t.get_text() for t in legend.get_texts())


def test_snapshot_regions_are_measured_along_the_route() -> None:
    """East 400 m, a left turn of radius 60 m, then north: a sphere of radius 12 m beside the
    northern leg at y = 150 lies 340 + 30π + 90 m along the route (the arc starts 60 m before
    the corner), so its region is that ± 12 m — not where the first leg's axis would put it."""
    from uavform.figures.snapshots import obstacle_regions

    sc = load_scenario("paper", {
        "leader.route": [[0.0, 0.0, 20.0], [400.0, 0.0, 20.0], [400.0, 300.0, 20.0]],
        "leader.turn_radius": 60.0, "simulation.duration": 1.0,
        "obstacles": [{"center": [430.0, 150.0, 20.0], "radius": 12.0}],
    })  # fmt: skip
    run = simulate(sc, backend="numpy")
    sigma = 340.0 + 30.0 * math.pi + 90.0
    ((lo, hi),) = obstacle_regions(run)
    assert (lo, hi) == pytest.approx((sigma - 12.0, sigma + 12.0), abs=1e-9)
