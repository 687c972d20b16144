"""Animations of a run for slides and papers: GIF (Pillow) or MP4 (ffmpeg), made by matplotlib.

Contract: :func:`write_animation` draws the run frame by frame with a
:class:`~matplotlib.animation.FuncAnimation` on its own :class:`~matplotlib.figure.Figure`
(no pyplot, nothing global is changed) and saves it. Frames are taken every ``speed / fps``
simulated seconds from the first sample, and the last sample is always the last frame
(:func:`animation_times`); each shows the obstacles, the route when there is one (drawn
once), fading trails, the UAVs, their desired positions, the leader, the time, the formation
mode and the live minimum separation and clearance. ``view="top"`` draws the x–y plane,
``"3d"`` a 3-D box; both at equal scale.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, cast

import matplotlib as mpl
import numpy as np
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.colors import to_rgba_array
from matplotlib.figure import Figure
from matplotlib.transforms import Affine2D
from numpy.typing import NDArray

from uavform.figures import style as ps
from uavform.figures.obstacles import draw_outlines, draw_solids
from uavform.figures.outlines import is_moving, parts_extent
from uavform.figures.route import draw_route
from uavform.results.series import clearance_of, mode_windows, separation_of

if TYPE_CHECKING:
    from uavform.results.run import Run

__all__ = [
    "FORMATS",
    "VIEWS",
    "AnimationError",
    "animation_times",
    "find_ffmpeg",
    "write_animation",
]

Array = NDArray[np.float64]
Format = Literal["gif", "mp4"]
View = Literal["top", "3d"]

#: Output formats and views accepted by :func:`write_animation`.
FORMATS: tuple[Format, ...] = ("gif", "mp4")
VIEWS: tuple[View, ...] = ("top", "3d")

_TRAIL = 4.0  # s of past flight drawn behind each UAV, fading with age
_TRAIL_POINTS = 40  # at most this many samples per trail
_SMALL = 12  # up to this many UAVs get a colour each in the 3-D view (a swarm: one colour)


class AnimationError(RuntimeError):
    """The animation cannot be made as asked (e.g. MP4 without an ffmpeg binary)."""


def animation_times(t: Array, fps: float, speed: float) -> Array:
    """Simulated time of each frame, s: ``t[0] + k · speed / fps`` up to the last sample,
    which is always the last frame. ``t``: recorded sample times, s, ``(K+1,)``; so a run of
    ``T`` seconds gives ``ceil(T · fps / speed) + 1`` frames."""
    if not (fps > 0 and speed > 0):
        raise ValueError(f"fps and speed must be > 0 (got fps={fps}, speed={speed})")
    span = float(t[-1] - t[0])
    n = math.ceil(span * fps / speed - 1e-9) + 1 if span > 0 else 1
    return np.asarray(np.minimum(float(t[0]) + np.arange(n) * speed / fps, float(t[-1])))


def find_ffmpeg() -> str | None:
    """An ffmpeg executable: the one on ``PATH``, else imageio-ffmpeg's bundled binary."""
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:  # the package is there but has no binary for this platform
        return None


def _sample_index(t: Array, times: Array) -> NDArray[np.int64]:
    """Index of the recorded sample nearest to each time in ``times``."""
    right = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    left = right - 1
    nearer_left = (times - t[left]) <= (t[right] - times)
    return np.where(nearer_left, left, right).astype(np.int64)


class _Scene:
    """The artists of one animation and how each frame moves them."""

    def __init__(self, run: Run, view: View, times: Array, follow: bool):
        self.run, self.view, self.times, self.follow = run, view, times, follow
        self.is3d = view == "3d"
        self.k = _sample_index(run.t, times) if len(run.t) > 1 else np.zeros(len(times), int)
        pos = run.position[self.k]
        self.sep = separation_of(pos)
        self.clear = clearance_of(pos, run.scenario, run.t[self.k]).min(axis=1, initial=np.inf)
        self.windows = mode_windows(run.t, run.mode)
        self.colors = to_rgba_array(ps.uav_colors(run.count))
        lo, hi = ps.data_extent(run, [0, 1, 2])
        # A window on the box around the leader and the desired positions (as replay.html).
        box = np.concatenate([run.desired_position, run.leader_position[:, None]], axis=1)
        lo_b, hi_b = box[..., :2].min(axis=1), box[..., :2].max(axis=1)  # (K+1, 2)
        self.centre = (lo_b + hi_b) / 2
        self.half = max(0.65 * float((hi_b - lo_b).max()) + 30.0, 60.0)
        self.lo, self.hi = lo, hi
        obstacles = run.scenario.obstacles
        boxes = [parts_extent(ob.parts()) for ob in obstacles]
        self.boxes = (np.array([b[0] for b in boxes]).reshape(-1, 3),
                      np.array([b[1] for b in boxes]).reshape(-1, 3))  # fmt: skip
        self.speeds = np.array([ob.velocity for ob in obstacles], dtype=np.float64).reshape(-1, 3)
        self.fig = Figure(figsize=(9.6, 6.0) if not self.is3d else (9.6, 7.2), dpi=100)
        FigureCanvasAgg(self.fig)
        if self.is3d:
            self.ax: Any = self.fig.add_subplot(projection="3d")
            self.fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.9)
        else:
            self.ax = self.fig.add_subplot()
            self.fig.subplots_adjust(left=0.09, right=0.98, bottom=0.09, top=0.88)
        self._static()

    # -- drawn once -------------------------------------------------------------------------
    def _static(self) -> None:
        ax, run = self.ax, self.run
        self.trails = LineCollection([], linewidths=1.6, zorder=3)
        if self.is3d:
            from mpl_toolkits.mplot3d.art3d import Line3DCollection

            self.solid: list[Any] = []
            if not self.follow:  # the obstacles at rest, once; the moving ones every frame
                still = [ob for ob in run.scenario.obstacles if not is_moving(ob)]
                draw_solids(ax, still, resolution=20)
            # Following, the route is cut to the window every frame (3-D lines are not
            # clipped): vertices every 1/40 of the window, so the cut ends near its walls.
            step = self.half / 40 if self.follow else None
            self.route = [
                (art, np.array(art.get_data_3d()))
                for art in draw_route(ax, run.scenario, run.leader_position, dims=3,
                                      label=False, step=step)
            ]  # fmt: skip
            self.trails = Line3DCollection([], linewidths=1.6)
            ax.add_collection(self.trails)
            groups = [[i] for i in range(run.count)] if run.count <= _SMALL else [None]
            self.uav_lines = [
                ax.plot(
                    [], [], [], "o", ms=5 if g else 2, color=self.colors[g[0]] if g else "#5c677d"
                )[0]
                for g in groups
            ]
            self.uav_groups = groups
            (self.goal,) = ax.plot([], [], [], "o", ms=7, mfc="none", mec="#555555", mew=1.0)
            (self.leader,) = ax.plot([], [], [], "D", ms=6, color=ps.LEADER_COLOR)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_zlabel("z (m)")
            ax.set_proj_type("ortho")
            ax.view_init(elev=30, azim=-125)
        else:
            drawn = draw_outlines(ax, run.scenario, label=False)
            draw_route(ax, run.scenario, run.leader_position, label=False)
            self.moving = [
                (art, np.asarray(ob.velocity))
                for ob, art in zip(run.scenario.obstacles, drawn, strict=True)
                if is_moving(ob)
            ]
            ax.add_collection(self.trails)
            small = run.count <= _SMALL
            first = run.position[0, :, :2]  # the first frame moves them where they belong
            self.goal = ax.scatter(
                *first.T, s=70 if small else 14, facecolors="none",
                edgecolors=self.colors, linewidths=1.2, zorder=4,
            )  # fmt: skip
            self.uavs = ax.scatter(
                *first.T, s=30 if small else 5, c=self.colors, linewidths=0, zorder=5
            )
            (self.leader,) = ax.plot([], [], "D", ms=8, color=ps.LEADER_COLOR, zorder=6)
            ax.set_aspect("equal", adjustable="box")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.grid(True, alpha=0.3)
        self.title = self.fig.text(0.02, 0.955, "", fontsize=13, va="center")
        self.badge = self.fig.text(
            0.98, 0.955, "", fontsize=12, va="center", ha="right",
            bbox={"boxstyle": "round,pad=0.35", "lw": 0},
        )  # fmt: skip
        self.info = self.fig.text(0.02, 0.915, "", fontsize=10, va="center", color="#333333")
        if not self.follow:
            self._limits(None)

    def _limits(self, centre: Array | None) -> None:
        """Axis limits: a window of fixed size around ``centre`` (m), or the whole run."""
        lo, hi, pad = self.lo, self.hi, 0.04 * float((self.hi - self.lo).max())
        if centre is None:
            x, y = (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)
        else:
            # The top view's window is as wide as its Axes, so equal scale leaves no gap.
            box, (w, h) = self.ax.get_position(), self.fig.get_size_inches()
            wide = 1.0 if self.is3d else (box.width * w) / (box.height * h)
            x = (centre[0] - self.half * wide, centre[0] + self.half * wide)
            y = (centre[1] - self.half, centre[1] + self.half)
        self.ax.set_xlim(*x)
        self.ax.set_ylim(*y)
        if self.is3d:
            z = (lo[2] - pad, hi[2] + pad)
            self.ax.set_zlim(*z)
            self.ax.set_box_aspect((x[1] - x[0], y[1] - y[0], z[1] - z[0]), zoom=1.0)

    # -- every frame ------------------------------------------------------------------------
    def _trail_segments(self, f: int) -> tuple[Array, Array]:
        run, k = self.run, int(self.k[f])
        first = int(np.searchsorted(run.t, run.t[k] - _TRAIL))
        idx = np.unique(np.linspace(first, k, min(_TRAIL_POINTS, k - first + 1)).astype(int))
        dims = 3 if self.is3d else 2
        path = run.position[idx][..., :dims]  # (P, N, dims)
        if len(idx) < 2:
            return np.empty((0, 2, dims)), np.empty((0, 4))
        seg = np.stack([path[:-1], path[1:]], axis=2)  # (P-1, N, 2, dims)
        age = np.linspace(0.08, 0.9, len(idx) - 1)  # oldest segment faintest
        rgba = np.repeat(self.colors[None], len(idx) - 1, axis=0).copy()
        rgba[..., 3] = age[:, None]
        return seg.transpose(1, 0, 2, 3).reshape(-1, 2, dims), rgba.transpose(1, 0, 2).reshape(
            -1, 4
        )

    def _solids(self, mid: Array | None, t: float) -> None:
        """The 3-D obstacles at time ``t`` s. Following (``mid``: the window's centre, m):
        those inside the moving window, cut at its walls (3-D Axes do not clip surfaces):
        vertices outside the window are moved onto it, so an obstacle the window cuts shows
        a flat face there, as a solid would. Otherwise only the moving ones (the others are
        drawn once)."""
        for art in self.solid:
            art.remove()
        lo_t, hi_t = self.boxes[0] + self.speeds * t, self.boxes[1] + self.speeds * t
        if mid is None:
            chosen = np.any(self.speeds != 0.0, axis=1)
            window = None
        else:
            window = (mid - self.half, mid + self.half)
            chosen = ((hi_t[:, :2] > window[0]) & (lo_t[:, :2] < window[1])).all(axis=1)
        obstacles = [ob for ob, c in zip(self.run.scenario.obstacles, chosen, strict=True) if c]
        self.solid = draw_solids(self.ax, obstacles, t=t, resolution=20, window=window)

    def update(self, f: int) -> list[Any]:
        run, k, t = self.run, int(self.k[f]), float(self.times[f])
        pos, goal, lead = run.position[k], run.desired_position[k], run.leader_position[k]
        mid = self.centre[k]
        if self.follow:
            self._limits(mid)
        seg, rgba = self._trail_segments(f)
        if self.is3d and self.follow:  # 3-D lines are not clipped to the box: drop what leaves it
            inside = (np.abs(seg[..., :2] - mid) <= self.half).all(axis=(1, 2))
            seg, rgba = seg[inside], rgba[inside]
        self.trails.set_segments(list(seg))
        self.trails.set_color(cast(Any, rgba))  # an (S, 4) RGBA array, one row per segment
        if self.is3d:
            for line, g in zip(self.uav_lines, self.uav_groups, strict=True):
                p = pos if g is None else pos[g]
                line.set_data_3d(p[:, 0], p[:, 1], p[:, 2])
            self.goal.set_data_3d(goal[:, 0], goal[:, 1], goal[:, 2])
            self.leader.set_data_3d([lead[0]], [lead[1]], [lead[2]])
            if self.follow:
                for art, xyz in self.route:
                    outside = (np.abs(xyz[:2].T - mid) > self.half).any(axis=1)
                    art.set_data_3d(*np.where(outside, np.nan, xyz))
            if self.follow or self.speeds.any():
                self._solids(mid if self.follow else None, float(run.t[k]))
        else:
            for artists, v in self.moving:  # a moving obstacle's footprint, moved by v t
                step = Affine2D().translate(v[0] * run.t[k], v[1] * run.t[k]) + self.ax.transData
                for art in artists:
                    art.set_transform(step)
            self.uavs.set_offsets(pos[:, :2])
            self.goal.set_offsets(goal[:, :2])
            self.leader.set_data([lead[0]], [lead[1]])
        single = any(a <= t < b or (t == b == float(run.t[-1])) for a, b in self.windows)
        self.title.set_text(f"{run.scenario.name}   t = {t:6.2f} s")
        self.badge.set_text("single file" if single else "V-shape")
        self.badge.set_color("#222222" if single else "white")
        box = self.badge.get_bbox_patch()
        if box is not None:  # always there: the text was made with a bbox
            box.set_facecolor(ps.SINGLE_FILE_COLOR if single else ps.MODE_LINE_COLOR)
        sep, cl = self.sep[f], self.clear[f]
        parts = [f"{run.count} UAVs"]
        if np.isfinite(sep):
            parts.append(f"min. separation {sep:.2f} m")
        if np.isfinite(cl):
            parts.append(f"min. clearance {cl:.2f} m")
        self.info.set_text("   ·   ".join(parts))
        return [self.trails, self.title, self.badge, self.info]


def write_animation(
    run: Run,
    path: str | Path,
    *,
    fmt: Format = "gif",
    view: View = "top",
    fps: int = 12,
    speed: float = 2.0,
    follow: bool = True,
    dpi: int = 100,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Draw ``run`` as an animation and save it at ``path``; returns ``path``.

    ``fmt``: ``"gif"`` (Pillow) or ``"mp4"`` (H.264 through ffmpeg, see :func:`find_ffmpeg`).
    ``fps``: frames per second of the file; ``speed``: simulated seconds per second of video;
    ``follow``: keep a fixed-size window on the leader (else the whole run). ``dpi``: pixels
    per inch of the 9.6-inch-wide figure. ``progress(done, total)`` is called per frame.
    Raises :class:`AnimationError` (MP4 without ffmpeg, a run without samples) and
    ``ValueError`` (a bad argument).
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {FORMATS} (got {fmt!r})")
    if view not in VIEWS:
        raise ValueError(f"view must be one of {VIEWS} (got {view!r})")
    if len(run.t) == 0:
        raise AnimationError("the run recorded no samples (--metrics-only): nothing to animate")
    times = animation_times(run.t, fps, speed)
    path = Path(path)
    writer: Any
    rc: dict[Any, Any] = {}
    if fmt == "gif":
        writer = PillowWriter(fps=fps)
    else:
        ffmpeg = find_ffmpeg()
        if ffmpeg is None:
            raise AnimationError(
                "MP4 needs ffmpeg: pip install 'uavform[video]' (brings imageio-ffmpeg), or put "
                "ffmpeg on PATH; or write a GIF (--format gif)"
            )
        rc["animation.ffmpeg_path"] = ffmpeg
        # yuv420p (what players expect) needs even pixel sizes: round them down if odd.
        even = ["-vf", "scale=trunc(iw/2)*2:trunc(ih/2)*2", "-pix_fmt", "yuv420p"]
        writer = FFMpegWriter(fps=fps, codec="libx264", extra_args=even)
    path.parent.mkdir(parents=True, exist_ok=True)
    scene = _Scene(run, view, times, follow)
    anim = FuncAnimation(scene.fig, scene.update, frames=len(times), blit=False, repeat=False)

    def step(i: int, n: int) -> None:
        if progress is not None:
            progress(i + 1, n)

    with mpl.rc_context(rc):  # the ffmpeg path for this call only
        anim.save(str(path), writer=writer, dpi=dpi, progress_callback=step)
    scene.fig.clear()
    return path
