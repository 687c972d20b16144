"""Draw docs/figures/detection.png: the restricted-space rule for extended shapes.

Run from the repository root: ``python docs/figures/detection.py``. Each obstacle is drawn to
scale in outline, with its core; the part of the core inside the detection slab is coloured by
what :func:`uavform.model.shapes.window_sides` says of it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon, Rectangle

from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.obstacles import obstacle_adapter
from uavform.figures.outlines import footprint
from uavform.model.shapes import window_sides

REACH, LATERAL = 75.0, 40.0  # the paper's R_det and W_det, m
LEADER = np.array([0.0, 0.0, 20.0])
OBSTACLES = [
    # a corridor: two walls along the route, 25 m either side
    {"shape": "wall", "points": [[40, 25], [160, 25]], "thickness": 4, "bottom": 0, "top": 60},
    {"shape": "wall", "points": [[30, -25], [60, -30], [150, -30]], "thickness": 4,
     "bottom": 0, "top": 60},
    # a sphere whose centre is beyond the window: not valid although its surface is inside
    {"center": [85.0, 45.0, 20.0], "radius": 14.0},
    # a building straddling the lateral edge, yawed
    {"shape": "box", "center": [20.0, -47.0, 20.0], "size": [24.0, 16.0, 40.0], "yaw": 20.0},
    # a pole too far aside
    {"shape": "cylinder", "center": [50.0, 58.0, 20.0], "radius": 5.0, "height": 40.0},
]  # fmt: skip


def _clip_to_slab(corners: np.ndarray) -> np.ndarray:
    """The core polygon clipped to 0 ≤ x ≤ R_det (the leader at the origin, flying east)."""
    pts = list(corners)
    for bound, sign in ((0.0, 1.0), (REACH, -1.0)):  # keep sign·(x − bound) ≥ 0
        out = []
        for k, p in enumerate(pts):
            q = pts[(k + 1) % len(pts)]
            p_in, q_in = sign * (p[0] - bound) >= 0.0, sign * (q[0] - bound) >= 0.0
            if p_in:
                out.append(p)
            if p_in != q_in:
                out.append(p + (bound - p[0]) / (q[0] - p[0]) * (q - p))
        pts = out
        if not pts:
            break
    return np.array(pts).reshape(-1, 2)


def main() -> None:
    """Draw and save the figure."""
    obstacles = [obstacle_adapter.validate_python(o) for o in OBSTACLES]
    params = ObstacleParams.from_lists([obstacles])
    fig, ax = plt.subplots(figsize=(8.0, 5.2))
    ax.add_patch(Rectangle((0, -LATERAL), REACH, 2 * LATERAL, color="0.9", zorder=0))
    ax.plot([0, REACH], [0, 0], color="0.6", lw=0.8, ls="--")
    d_f, d_r = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    for j, ob in enumerate(obstacles):
        names = []
        for _k, part in enumerate(ob.parts()):
            c, r = np.array(part.center), part.radius
            half, axis = np.array(part.half), np.array(part.axis)
            rel = c - LEADER
            left, right = window_sides(
                np.array(rel @ d_f), np.array(rel @ d_r), np.array(rel[2]), (np.array(r), half,
                np.array(axis)), (d_f, d_r), np.array(REACH), np.array(LATERAL),
            )  # fmt: skip
            # the core: the footprint shrunk by the rounding (a rectangle, a segment, a point)
            corners = footprint(part, grow=-r) if part.kind else c[None, :2]
            valid = bool(left or right)
            names.append("L" * bool(left) + "R" * bool(right))
            colour = "tab:red" if valid else "0.35"
            ax.add_patch(Polygon(footprint(part), closed=True, fill=False, ec="0.35", lw=1.0))
            if len(corners) == 1 or (half[0] == 0 and half[1] == 0):
                ax.plot(*c[:2], "o", color=colour, ms=4)
                continue
            if r > 0:  # a wall segment: draw its core line
                ax.plot(*corners.T, color="0.35", lw=2.5)
            inside = _clip_to_slab(corners)
            if valid and len(inside):
                if r > 0:
                    ax.plot(*inside.T, color=colour, lw=3.5)
                else:
                    ax.add_patch(Polygon(inside, closed=True, color=colour, alpha=0.6))
        sides = "".join(n for n in "LR" if any(n in x for x in names))
        label = {"L": "left", "R": "right", "LR": "both sides"}.get(sides, "not valid")
        anchor = params.center[0, j, 0, :2]
        ax.annotate(label, anchor, xytext=(6, 8), textcoords="offset points", fontsize=9)
    ax.plot(0, 0, marker=">", color="k", ms=11)
    ax.annotate("", (REACH, -66), (0, -66),
                arrowprops={"arrowstyle": "<->", "color": "0.4"})  # fmt: skip
    ax.text(REACH / 2, -68, "R_det", ha="center", va="top", fontsize=9)
    ax.annotate("", (-6, LATERAL), (-6, 0), arrowprops={"arrowstyle": "<->", "color": "0.4"})
    ax.text(-8, LATERAL / 2, "W_det", ha="right", va="center", fontsize=9, rotation=90)
    ax.set_aspect("equal")
    ax.set_xlim(-25, 175)
    ax.set_ylim(-78, 75)
    ax.set_xlabel("s, forward (m)")
    ax.set_ylabel("q, left (m)")
    ax.set_title("Restricted-space detection: valid parts of cores in red, each obstacle's side")
    fig.tight_layout()
    fig.savefig(Path(__file__).with_name("detection.png"), dpi=130)


if __name__ == "__main__":
    main()
