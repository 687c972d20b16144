"""Every figure and the animation on a world of every shape (tests/data/every-shape.toml: a
sphere, a cylinder, a yawed box, a bent wall and a cylinder crossing at 15 m/s): they draw
without error, and the obstacles they draw stand where the scenario file puts them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.patches import Circle, PathPatch, Polygon
from mpl_toolkits.mplot3d.art3d import Poly3DCollection
from PIL import Image

import uavform.figures.animate as animate_module
from uavform import Run, load_scenario, simulate
from uavform.figures.animate import _Scene, animation_times, write_animation
from uavform.figures.obstacles import solid_faces
from uavform.figures.plots import FIGURES, plot_trajectories_3d, plot_trajectories_xy
from uavform.figures.snapshots import obstacle_regions, plot_snapshots, snapshot_times

WORLD = Path(__file__).parents[1] / "data" / "every-shape.toml"
MOVER = (260.0, 80.0)  # the crossing cylinder's centre at t = 0 (m) and ...
SPEED = -15.0  # ... its speed along y (m/s)


@pytest.fixture(scope="module")
def run() -> Run:
    return simulate(load_scenario(WORLD))  # 16 s at Δt = 0.02 s, on numpy


def _box_corners() -> np.ndarray:
    """The box of the file (centre (230, 38), 20 × 10 m, yaw 30°), corners by hand."""
    psi = math.radians(30.0)
    return np.array([(230.0 + x * math.cos(psi) - y * math.sin(psi),
                      38.0 + x * math.sin(psi) + y * math.cos(psi))
                     for x, y in ((10, 5), (-10, 5), (-10, -5), (10, -5))])  # fmt: skip


def _circles(ax: object) -> list[Circle]:
    return [p for p in ax.patches if isinstance(p, Circle)]  # type: ignore[attr-defined]


@pytest.mark.parametrize("stem", list(FIGURES))
def test_every_figure_draws_a_world_of_every_shape(run: Run, stem: str) -> None:
    drawn = FIGURES[stem](run)
    for ax in drawn if isinstance(drawn, list) else [drawn]:
        FigureCanvasAgg(ax.figure).draw()  # renders: a bad artist fails here, not only when saved


def test_top_view_draws_each_shape_to_scale(run: Run) -> None:
    ax = plot_trajectories_xy(run)
    (box,) = [p for p in ax.patches if isinstance(p, Polygon)]
    assert box.get_xy()[:4] == pytest.approx(_box_corners(), abs=1e-9)
    (wall,) = [p for p in ax.patches if isinstance(p, PathPatch)]
    ext = wall.get_path().get_extents()  # the capsules of (260,-30)-(285,-25)-(300,-45), r 1.5
    assert (ext.x0, ext.x1) == pytest.approx((258.5, 301.5), abs=0.05)
    assert (ext.y0, ext.y1) == pytest.approx((-46.5, -23.5), abs=0.05)
    circles = {(round(c.center[0], 6), round(c.center[1], 6), c.radius) for c in _circles(ax)}
    end = MOVER[1] + SPEED * float(run.t[-1])
    assert {(160.0, 40.0, 8.0), (190.0, -35.0, 5.0), (260.0, 80.0, 4.0)} <= circles
    assert (260.0, end, 4.0) in circles  # the crossing one, faded, where it is at the end
    rings = [c for c in ax.collections if isinstance(c, LineCollection) and c.get_linestyle()]
    assert len(rings) >= 5  # a repulsion outline d_obs outside each obstacle, and the wall's


def test_3d_view_draws_a_solid_for_every_part(run: Run) -> None:
    ax = plot_trajectories_3d(run)
    FigureCanvasAgg(ax.figure).draw()  # 3-D collections project their faces when drawn
    (solid,) = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    # sphere: 24 × 12 quadrilaterals; each prism: 2 caps + one side per footprint edge: the
    # two cylinders 24 edges, the box 4, each of the wall's 2 segments 26 (two half circles of
    # 12 chords, and its two long sides)
    assert len(solid.get_paths()) == 24 * 12 + 2 * (2 + 24) + (2 + 4) + 2 * (2 + 26)
    labels = ax.get_legend().get_texts()
    assert any("moving obstacle" in t.get_text() for t in labels)


def test_snapshots_cover_the_shapes_along_the_route_and_move_the_mover(run: Run) -> None:
    # from the sphere's near side (160 − 8) to the wall's far end (300 + 1.5): one region
    # (the gaps are shorter than the formation plus 2 d_obs)
    assert obstacle_regions(run) == [pytest.approx((152.0, 301.5), abs=1e-6)]
    snaps = snapshot_times(run)
    assert [s.phase for s in snaps] == ["before", "within", "after"]
    for snap, ax in zip(snaps, plot_snapshots(run), strict=True):
        y = MOVER[1] + SPEED * float(run.t[snap.index])
        centres = [c.center for c in _circles(ax) if c.radius == 4.0]
        assert centres == [pytest.approx((260.0, y))]  # drawn where it is at that moment


def test_animation_moves_the_crossing_obstacle(
    run: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    times = animation_times(run.t, 2, 4.0)  # a frame every 2 s
    top = _Scene(run, "top", times, follow=False)
    ((artists, _),) = top.moving
    for f in (1, len(times) - 1):
        top.update(f)
        top.fig.canvas.draw()
        (circle,) = artists
        x, y = circle.get_transform().transform((0.0, 0.0))  # the unit circle's centre
        x0, y0 = top.ax.transData.transform(MOVER)
        x1, y1 = top.ax.transData.transform((MOVER[0], MOVER[1] + SPEED * times[f]))
        assert (x, y) == pytest.approx((x1, y1), abs=1e-6) and (x1, y1) != (x0, y0)
    calls: list[tuple[list[object], float]] = []

    def spy(ax: object, obstacles: list[object], **kw: object) -> list[object]:
        calls.append((list(obstacles), float(kw.get("t", 0.0))))  # type: ignore[arg-type]
        return real(ax, obstacles, **kw)  # type: ignore[arg-type]

    real = animate_module.draw_solids
    monkeypatch.setattr(animate_module, "draw_solids", spy)
    solid = _Scene(run, "3d", times, follow=False)
    assert len(calls[0][0]) == 4  # the four at rest, drawn once
    for f in (1, 3):
        solid.update(f)
        moved, t = calls[-1]
        assert [ob.velocity for ob in moved] == [(0.0, SPEED, 0.0)]  # type: ignore[attr-defined]
        assert t == pytest.approx(times[f], abs=run.scenario.simulation.dt)
        ys = np.vstack(solid_faces(moved, t))[:, 1]  # type: ignore[arg-type]
        assert (ys.min(), ys.max()) == pytest.approx(
            (MOVER[1] + SPEED * t - 4, MOVER[1] + SPEED * t + 4)
        )
        assert isinstance(solid.solid[0], Poly3DCollection)
    out = write_animation(run, tmp_path / "shapes.gif", view="3d", fps=1, speed=8.0, dpi=40)
    with Image.open(out) as im:
        assert im.n_frames == len(animation_times(run.t, 1, 8.0))
