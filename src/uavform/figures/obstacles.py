"""The obstacles of a scenario drawn to scale with matplotlib: top-view outlines, 3-D solids,
and where the moving ones go.

Contract: every helper draws into the Axes it is given and returns the artists it made, so an
animation can move or replace them; matplotlib is imported by the helpers, not by the module.
Shapes come from the scenario's ``[[obstacles]]`` through their parts
(:mod:`uavform.figures.outlines`): spheres and cylinders are circles from above, boxes their
rotated rectangles, walls the union of their segments' capsules; in 3-D every part is a
translucent solid. An obstacle with a velocity ``v`` stands at ``c(t) = c(0) + v t`` (m, s).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from uavform.figures.outlines import (
    footprint,
    is_moving,
    outline_pieces,
    part_edges,
    part_faces,
    parts_extent,
    shift_at,
)
from uavform.figures.style import OBSTACLE_EDGE, OBSTACLE_FACE

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from uavform.config.obstacles import Obstacle
    from uavform.config.scenario import Scenario

__all__ = [
    "MOTION_LABEL",
    "MOTION_LABEL_3D",
    "OBSTACLE_LABEL",
    "draw_motion",
    "draw_outlines",
    "draw_solids",
    "solid_faces",
]

Array = NDArray[np.float64]

#: Legend text of the obstacles in every figure.
OBSTACLE_LABEL = "obstacle (to scale)"
#: Legend text of the paths of moving obstacles.
MOTION_LABEL = "moving obstacle: path over the run (faded: at the end)"
MOTION_LABEL_3D = "moving obstacle: path of its centre over the run"


def _fill(ax: Axes, obstacle: Obstacle, shift: Array, style: dict[str, Any]) -> list[Any]:
    """The filled footprint of one obstacle (a circle, a polygon, or the union of several)."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Circle, PathPatch, Polygon
    from matplotlib.path import Path

    parts = obstacle.parts()
    if len(parts) == 1 and parts[0].half[0] == parts[0].half[1] == 0.0:  # sphere, cylinder
        c = np.asarray(parts[0].center[:2]) + shift[:2]
        return [ax.add_patch(Circle((c[0], c[1]), parts[0].radius, **style))]
    if len(parts) == 1:
        return [ax.add_patch(Polygon(footprint(parts[0], 0.0, shift), closed=True, **style))]
    # Counter-clockwise footprints in one path: filled by the nonzero rule, their union is
    # painted once (no darker overlaps at the joints); its outline is drawn on its own.
    polys = [footprint(p, 0.0, shift) for p in parts]
    path = Path.make_compound_path(*[Path(np.vstack([q, q[:1]]), closed=True) for q in polys])
    edge = style.get("edgecolor", OBSTACLE_EDGE)
    fill = ax.add_patch(PathPatch(path, **{**style, "edgecolor": "none"}))
    lines = LineCollection(
        outline_pieces(parts, 0.0, shift), colors=edge, linewidths=style.get("lw", 1.0),
        linestyles=style.get("ls", "-"), alpha=style.get("alpha"), zorder=style.get("zorder", 1),
    )  # fmt: skip
    ax.add_collection(lines)
    return [fill, lines]


def draw_outlines(
    ax: Axes,
    scenario: Scenario,
    *,
    t: float = 0.0,
    influence: bool = False,
    label: bool = True,
    faded: bool = False,
) -> list[list[Any]]:
    """The horizontal footprints of the obstacles at time ``t`` s, filled, to scale (m, x–y).

    With ``influence``, also a dotted outline ``d_obs`` m outside each footprint, where the
    APF repulsion starts. ``faded``: a light, dashed copy (where a moving obstacle ends up).
    Returns the artists of each obstacle, in the scenario's order.
    """
    from matplotlib.collections import LineCollection

    d_obs = scenario.control.d_obs
    out = []
    for j, ob in enumerate(scenario.obstacles):
        first = label and j == 0
        shift = shift_at(ob, t)
        style: dict[str, Any] = {
            "facecolor": OBSTACLE_FACE, "edgecolor": OBSTACLE_EDGE, "alpha": 0.6, "lw": 1.0,
            "zorder": 1, "label": OBSTACLE_LABEL if first else None,
        }  # fmt: skip
        if faded:
            style.update(alpha=0.18, ls="--", label=None)
        artists = _fill(ax, ob, shift, style)
        if influence:
            ring = LineCollection(
                outline_pieces(ob.parts(), d_obs, shift), colors=OBSTACLE_EDGE,
                linestyles=":", linewidths=0.8, zorder=1,
                label=f"repulsion starts (d_obs = {d_obs:g} m from the surface)" if first else None,
            )  # fmt: skip
            ax.add_collection(ring)
            artists.append(ring)
        out.append(artists)
    return out


def draw_motion(ax: Any, scenario: Scenario, duration: float, *, dims: int = 2) -> list[Any]:
    """Where the moving obstacles go over ``duration`` s: a dashed arrow from their centre at
    ``t = 0`` to where it is at the end (x–y when ``dims = 2``, 3-D Axes when ``3``), and, in
    the top view, their faded footprint at the end. Returns the artists made."""
    out: list[Any] = []
    first = True
    for ob in scenario.obstacles:
        if not is_moving(ob):
            continue
        lo, hi = parts_extent(ob.parts())
        a = (lo + hi) / 2
        b = a + shift_at(ob, duration)
        name = MOTION_LABEL if first else None
        first = False
        if dims == 3:
            name = name and MOTION_LABEL_3D
            out += ax.plot(*np.stack([a, b]).T, "--", color=OBSTACLE_EDGE, lw=1.2, label=name)
            out += ax.plot(*b[:, None], ">", color=OBSTACLE_EDGE, ms=5)
            continue
        out += ax.plot(*np.stack([a, b])[:, :2].T, "--", color=OBSTACLE_EDGE, lw=1.2, label=name)
        out.append(
            ax.annotate("", xy=(b[0], b[1]), xytext=(a[0], a[1]), zorder=2,
                        arrowprops={"arrowstyle": "->", "color": OBSTACLE_EDGE, "lw": 1.2})
        )  # fmt: skip
        solo = scenario.model_copy(update={"obstacles": [ob]})
        out += draw_outlines(ax, solo, t=duration, label=False, faded=True)[0]
    return out


def solid_faces(obstacles: Sequence[Obstacle], t: float, resolution: int = 24) -> list[Array]:
    """Every surface polygon ``(k, 3)`` m of ``obstacles`` at time ``t`` s
    (:func:`uavform.figures.outlines.part_faces`)."""
    return [
        face
        for ob in obstacles
        for part in ob.parts()
        for face in part_faces(part, resolution, shift_at(ob, t))
    ]


def draw_solids(
    ax: Any,
    obstacles: Sequence[Obstacle],
    *,
    t: float = 0.0,
    resolution: int = 24,
    window: tuple[Array, Array] | None = None,
) -> list[Any]:
    """The obstacles at time ``t`` s as translucent solids on a 3-D Axes, with their rims and
    sharp edges (:func:`uavform.figures.outlines.part_edges`) drawn thinly.

    ``window``: lower and upper x–y corners m ``(2,)``; vertices outside are moved onto its
    walls, so an obstacle the window cuts shows a flat face there (3-D Axes do not clip).
    Returns the artists made: a :class:`~mpl_toolkits.mplot3d.art3d.Poly3DCollection` and,
    when there are edges, a ``Line3DCollection`` (none when there is nothing to draw).
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    faces = solid_faces(obstacles, t, resolution)
    if not faces:
        return []
    edges = [
        line
        for ob in obstacles
        for part in ob.parts()
        for line in part_edges(part, resolution, shift_at(ob, t))
    ]
    if window is not None:
        lo, hi = window
        faces = [np.column_stack([np.clip(f[:, :2], lo, hi), f[:, 2]]) for f in faces]
        edges = [np.column_stack([np.clip(e[:, :2], lo, hi), e[:, 2]]) for e in edges]
    solid = Poly3DCollection(faces, facecolors=OBSTACLE_FACE, alpha=0.35, linewidths=0.0,
                             shade=True)  # fmt: skip
    out = [solid]
    if edges:  # spheres alone have none
        out.append(Line3DCollection(edges, colors=OBSTACLE_EDGE, linewidths=0.6, alpha=0.6))
    for art in out:
        art.set_clip_on(False)  # a zoomed 3-D box reaches past the square Axes it lives in
        ax.add_collection3d(art, autolim=False)  # the figures set their own limits
    return out
