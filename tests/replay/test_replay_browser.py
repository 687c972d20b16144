"""replay.html in a real browser: headless Chromium (the system's), driven by Playwright.

No browser is downloaded: Playwright launches ``chromium`` from PATH (Debian's package;
``.ci/run`` installs it). Where it or Playwright is missing these tests fail under ``CI=true``
and are skipped otherwise. Every test saves a screenshot under its pytest tmp folder, and also
into ``$UAVFORM_SCREENSHOTS`` when that is set, for a person to look at.
"""

from __future__ import annotations

import base64
import itertools
import json
import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavform import Run, load_scenario, simulate
from uavform.cli.main import main
from uavform.figures.style import SINGLE_FILE_COLOR
from uavform.output.folder import write_run_folder
from uavform.replay import write_replay

ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
LOCAL = ("file:", "data:", "about:", "blob:")  # anything else is a network request


def _unavailable(reason: str) -> None:
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI must run the browser tests)")
    pytest.skip(reason)


def _chromium() -> str:
    exe = os.environ.get("UAVFORM_CHROMIUM") or shutil.which("chromium")
    if exe is None:
        _unavailable("no chromium on PATH (apt-get install chromium)")
    return str(exe)


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """One Chromium with a fresh profile for this module; each test opens its own page."""
    exe = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("playwright is not installed (pip install -e '.[test]')")
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=exe,
            headless=True,
            args=ARGS,
            viewport={"width": 1400, "height": 820},
        )
        yield context
        context.close()


@dataclass
class Page:
    """An open replay page and what it did: console errors, requests, dialogs."""

    page: Any
    errors: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    dialogs: list[str] = field(default_factory=list)
    shots: Path | None = None

    def text(self, selector: str) -> str:
        return str(self.page.inner_text(selector))

    def time(self) -> float:
        return float(self.text("#time").split(" s")[0])

    def frame(self) -> int:
        return int(self.page.get_attribute("#views", "data-frame"))

    def slide_to(self, t: float) -> None:
        """What a drag of the slider does: set its value, fire ``input``."""
        self.page.eval_on_selector(
            "#slider",
            "(el, v) => { el.value = v; el.dispatchEvent(new Event('input', {bubbles: true})); }",
            str(t),
        )
        # the page marks #views data-drawing="0" once every shown view has painted the frame
        self.page.wait_for_selector("#views[data-drawing='0']", timeout=30_000)

    def screenshot(self, name: str) -> Path:
        assert self.shots is not None
        path = self.shots / f"{name}.png"
        self.page.screenshot(path=str(path))
        extra = os.environ.get("UAVFORM_SCREENSHOTS")
        if extra:
            Path(extra).mkdir(parents=True, exist_ok=True)
            shutil.copy(path, Path(extra) / path.name)
        return path

    def assert_clean(self) -> None:
        assert self.errors == [], self.errors
        assert [u for u in self.requests if not u.startswith(LOCAL)] == []
        assert self.dialogs == []


@pytest.fixture
def open_page(browser: Any, tmp_path: Path) -> Iterator[Any]:
    pages: list[Any] = []

    def opener(html: Path) -> Page:
        page = browser.new_page()
        pages.append(page)
        seen = Page(page, shots=tmp_path)
        page.on("console", lambda m: m.type == "error" and seen.errors.append(m.text))
        page.on("pageerror", lambda e: seen.errors.append(f"uncaught: {e}"))
        page.on("request", lambda r: seen.requests.append(r.url))

        def dialog(d: Any) -> None:
            seen.dialogs.append(f"{d.type}: {d.message}")
            d.dismiss()

        page.on("dialog", dialog)
        page.goto(html.resolve().as_uri())
        page.wait_for_selector("body[data-ready='1']", timeout=60_000)
        return seen

    yield opener
    for page in pages:
        page.close()


@pytest.fixture(scope="module")
def paper(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """The whole paper run (32 s, both single-file windows): its replay.html and metrics."""
    folder = tmp_path_factory.mktemp("paper") / "run"
    write_run_folder(simulate(load_scenario("paper")), folder, figures=False)
    return folder / "replay.html", json.loads((folder / "metrics.json").read_text())


def test_page_loads_offline_without_errors(open_page: Any, paper: tuple[Path, Any]) -> None:
    p = open_page(paper[0])
    p.page.click("#play")
    p.page.wait_for_timeout(800)
    p.page.click("#play")
    p.screenshot("paper-loaded")
    p.assert_clean()
    files = [u for u in p.requests if u.startswith("file:")]
    assert files == [paper[0].resolve().as_uri()]  # the page itself, and no other file
    assert p.text("#scenario-name") == "paper"


def test_scene_is_drawn(open_page: Any, paper: tuple[Path, Any]) -> None:
    p = open_page(paper[0])
    p.slide_to(8.0)
    shot = p.screenshot("paper-scene")
    # top view (SVG): every UAV, every desired position and the leader is a marker
    points = p.page.eval_on_selector_all("#view-top .scatterlayer path.point", "els => els.length")
    assert points == 5 + 5 + 1
    trails = p.page.eval_on_selector_all(
        "#view-top .scatterlayer path.js-line", "els => els.filter(e => e.getAttribute('d')).length"
    )
    assert trails >= 5  # at least one drawn trail band per UAV
    circles = p.page.eval_on_selector_all("#view-top .shapelayer path", "els => els.length")
    assert circles == len(load_scenario("paper").obstacles)  # one outline per obstacle
    # 3-D view (WebGL canvas): the rendered pixels are not blank
    box = p.page.locator("#view-3d").bounding_box()
    corners = (box["x"], box["y"], box["x"] + box["width"], box["y"] + box["height"])
    from PIL import Image

    with Image.open(shot) as im:
        crop = np.asarray(im.convert("L").crop(tuple(int(c) for c in corners)))
    assert (crop < 200).mean() > 0.01  # spheres, paths and axes cover part of the view
    p.assert_clean()


def test_slider_shows_the_formation_mode(open_page: Any, paper: tuple[Path, Any]) -> None:
    html, metrics = paper
    windows = metrics["single_file_windows"]
    assert len(windows) >= 1
    p = open_page(html)
    a, b = windows[0]
    p.slide_to((a + b) / 2)
    assert p.text("#mode") == "single file"
    assert p.page.get_attribute("#mode", "data-mode") == "single-file"
    r, g, bl = (int(SINGLE_FILE_COLOR[i : i + 2], 16) for i in (1, 3, 5))
    style = p.page.eval_on_selector("#mode", "el => getComputedStyle(el).backgroundColor")
    assert style == f"rgb({r}, {g}, {bl})"  # the single-file colour of the mode figure
    assert p.time() == pytest.approx((a + b) / 2, abs=0.006)
    assert p.frame() == round((a + b) / 2 / 0.05)  # frames every 0.05 s: the nearest one
    p.screenshot("paper-single-file")
    p.slide_to(a / 2)  # before the first window: the V
    assert p.text("#mode") == "V-shape"
    assert p.page.get_attribute("#mode", "data-mode") == "v-shape"
    p.slide_to(windows[-1][1] + 1.0)  # after the last one: the V again
    assert p.text("#mode") == "V-shape"
    p.screenshot("paper-v-shape")
    p.assert_clean()


def test_play_advances_time_and_pause_stops_it(open_page: Any, paper: tuple[Path, Any]) -> None:
    p = open_page(paper[0])
    assert p.time() == 0.0 and p.frame() == 0
    p.page.select_option("#speed", "4")
    p.page.click("#play")
    p.page.wait_for_timeout(1500)
    assert "pause" in p.text("#play")
    p.page.click("#play")
    paused_at, frame = p.time(), p.frame()
    assert paused_at > 1.0 and frame > 0  # 4× for 1.5 s of wall time: well past 1 s
    p.page.wait_for_timeout(500)
    assert p.time() == paused_at and "play" in p.text("#play")
    p.screenshot("paper-played")
    p.slide_to(31.9)
    p.page.click("#play")
    p.page.wait_for_timeout(1200)
    assert p.time() == 32.0 and "play" in p.text("#play")  # it stops at the end
    p.assert_clean()


def test_scenario_text_shows_as_text_and_runs_nothing(open_page: Any, tmp_path: Path) -> None:
    evil = "<script>alert(1)</script>"
    toml = tmp_path / "evil.toml"
    toml.write_text(
        f'name = "evil"\ndescription = "{evil}"\n[simulation]\nduration = 2.0\n', encoding="utf-8"
    )
    out = tmp_path / "evil-run"
    assert main(["run", str(toml), "--out", str(out), "--no-figures"]) == 0
    page_file = out / "replay.html"
    assert evil not in page_file.read_text(encoding="utf-8")
    p = open_page(page_file)
    p.page.wait_for_timeout(500)
    assert p.text("#scenario-description") == evil
    assert p.page.eval_on_selector_all("script", "els => els.length") == 3  # nothing injected
    assert p.page.title() == "evil — uavform replay"
    p.screenshot("evil-description")
    p.assert_clean()  # no dialog opened, no error, no request


def _synthetic_swarm(n_t: int = 101) -> Run:
    """A 1,000-UAV block crossing the swarm scenario's forest at 25 m/s, made without
    simulating (cheap): 40 s recorded every 0.4 s, as ``--record-every 20`` records it."""
    sc = load_scenario("swarm")
    t = np.linspace(0.0, 40.0, n_t)
    start = np.array(sc.start_positions())
    shift = np.zeros((n_t, 1, 3))
    shift[:, 0, 0] = 25.0 * t
    pos = start[None] + shift
    n = start.shape[0]
    lead = np.array(sc.leader.start)[None] + shift[:, 0]
    vel = np.zeros_like(pos)
    vel[..., 0] = 25.0
    mode = (t > 12.0) & (t < 20.0)
    return Run(
        scenario=sc, t=t, position=pos, velocity=vel, command=np.zeros_like(pos),
        offset=start[None] - np.array(sc.leader.start) + np.zeros((n_t, n, 3)),
        leader_position=lead, leader_velocity=vel[:, 0], mode=mode,
        centre_error=np.zeros(n_t), step=np.arange(n_t) * 20,
    )  # fmt: skip


def test_a_1000_uav_swarm_stays_usable(open_page: Any, tmp_path: Path) -> None:
    html = write_replay(_synthetic_swarm(), tmp_path / "replay.html", metrics={})
    assert html.stat().st_size < 15e6
    p = open_page(html)
    assert "all 1000 UAVs" in p.text("#note")
    started = p.page.evaluate("performance.now()")
    p.slide_to(16.0)
    assert p.frame() == 40  # 101 frames 0.4 s apart
    took = p.page.evaluate("performance.now()") - started
    # a hang, not a speed: the frame's time on a quiet machine is benchmarks' business, and a
    # shared one (the suite runs on every core) can take seconds
    assert took < 30_000, f"one frame of 1,000 UAVs took {took:.0f} ms"
    assert p.text("#mode") == "single file"
    points = p.page.eval_on_selector_all("#view-top .scatterlayer path.point", "els => els.length")
    assert points == 1000 + 1000 + 1
    p.screenshot("swarm-1000")
    p.assert_clean()


WORLD = Path(__file__).parents[1] / "data" / "every-shape.toml"
_LAYOUT = """() => document.getElementById('view-top').layout.shapes.map((s) => ({
  type: s.type, name: s.name, path: s.path || null, x0: s.x0, x1: s.x1, y0: s.y0, y1: s.y1 }))"""
_MOVING_MESH = """() => { const d = document.getElementById('view-3d').data
  .find((t) => t.name === 'moving obstacles'); return [Math.min(...d.y), Math.max(...d.y)]; }"""


@pytest.fixture(scope="module")
def every_shape(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    """The replay of tests/data/every-shape.toml (a sphere, a cylinder, a yawed box, a bent
    wall and a cylinder crossing the route at 15 m/s)."""
    sc = load_scenario(WORLD)
    html = write_replay(simulate(sc), tmp_path_factory.mktemp("shapes") / "replay.html")
    return html, sc


def _vertices(path: str) -> np.ndarray:
    return np.array(
        [[float(v) for v in xy.split(",")] for xy in re.findall(r"[ML]([^MLZ]+)", path)]
    )


def test_a_world_of_every_shape_is_drawn_and_the_crossing_one_moves(
    open_page: Any, every_shape: tuple[Path, Any]
) -> None:
    from uavform.figures.outlines import outline_pieces

    html, sc = every_shape
    p = open_page(html)
    shapes = p.page.evaluate(_LAYOUT)
    # one layout shape per obstacle, and the wall's outline as a second one
    assert [s["type"] for s in shapes] == ["circle", "circle", "path", "path", "path", "circle"]
    assert p.page.eval_on_selector_all("#view-top .shapelayer path", "els => els.length") == 6
    sphere, cylinder = shapes[0], shapes[1]
    assert (sphere["x0"], sphere["x1"], sphere["y0"], sphere["y1"]) == (152, 168, 32, 48)
    assert (cylinder["x0"], cylinder["x1"], cylinder["y0"], cylinder["y1"]) == (185, 195, -40, -30)
    psi = np.radians(30.0)  # the box: centre (230, 38), 20 × 10 m, yaw 30°, corners by hand
    corners = [(230 + x * np.cos(psi) - y * np.sin(psi), 38 + x * np.sin(psi) + y * np.cos(psi))
               for x, y in ((10, 5), (-10, 5), (-10, -5), (10, -5))]  # fmt: skip
    assert _vertices(shapes[2]["path"]) == pytest.approx(np.array(corners), abs=2e-3)
    # the wall's outline: on the union's boundary (1.5 m from the polyline, by hand) and as
    # long as the figures' (outlines.py)
    pieces = [_vertices("M" + part) for part in shapes[4]["path"].split("M")[1:]]
    drawn = np.vstack(pieces)
    corners = np.array([(260.0, -30.0), (285.0, -25.0), (300.0, -45.0)])
    dist = np.full(len(drawn), np.inf)
    for a, b in itertools.pairwise(corners):
        s = np.clip(((drawn - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        dist = np.minimum(dist, np.linalg.norm(drawn - (a + s[:, None] * (b - a)), axis=1))
    assert dist == pytest.approx(np.full(len(drawn), 1.5), abs=2e-3)
    length = sum(np.linalg.norm(np.diff(q, axis=0), axis=1).sum() for q in pieces)
    figure = sum(
        np.linalg.norm(np.diff(q, axis=0), axis=1).sum()
        for q in outline_pieces(sc.obstacles[3].parts())
    )
    assert length == pytest.approx(figure, rel=1e-3)
    assert "obstacle (to scale)" in p.text("#legend")
    assert "moving obstacle" in p.text("#legend")
    t_frames = json.loads(p.page.inner_text("#replay-data"))["t"]
    for t in (2.0, 8.0):
        p.slide_to(t)
        at = t_frames[p.frame()]  # the time of the frame shown, s
        mover = p.page.evaluate(_LAYOUT)[5]
        y_c = 80.0 - 15.0 * at  # c(t) = c(0) + v t
        assert ((mover["x0"] + mover["x1"]) / 2, (mover["y0"] + mover["y1"]) / 2) == (
            pytest.approx(260.0), pytest.approx(y_c, abs=1e-6))  # fmt: skip
        assert p.page.evaluate(_MOVING_MESH) == pytest.approx([y_c - 4.0, y_c + 4.0], abs=1e-6)
        p.screenshot(f"every-shape-{t:g}")
    p.page.uncheck("#follow")
    p.page.wait_for_selector("#views[data-drawing='0']", timeout=30_000)
    still = p.page.eval_on_selector_all(
        "#view-top .shapelayer path", "els => els.map((e) => e.getAttribute('d'))"
    )
    p.slide_to(2.0)
    back = p.page.eval_on_selector_all(
        "#view-top .shapelayer path", "els => els.map((e) => e.getAttribute('d'))"
    )
    assert back[:5] == still[:5] and back[5] != still[5]  # only the crossing one moved
    p.screenshot("every-shape-whole")
    p.assert_clean()


ROUTE_COLOR_RGB = "rgb(184, 134, 11)"  # uavform.figures.route.ROUTE_COLOR, #b8860b
_ROUTE_TRACES = """(id) => document.getElementById(id).data
  .filter((t) => t.name === 'route' || t.name === 'route waypoints')
  .map((t) => ({ name: t.name, x: t.x, y: t.y, z: t.z || null,
    dash: t.line ? t.line.dash : null }))"""


def _route_pixels(shot: Path, box: dict[str, float]) -> int:
    """Pixels of the route's colour (±10 per channel) inside ``box`` of a screenshot."""
    from PIL import Image

    corners = (box["x"], box["y"], box["x"] + box["width"], box["y"] + box["height"])
    with Image.open(shot) as im:
        crop = np.asarray(im.convert("RGB").crop(tuple(int(c) for c in corners)), dtype=int)
    return int((np.abs(crop - np.array([184, 134, 11])).max(axis=-1) <= 10).sum())


def test_a_route_is_drawn_in_both_views_and_none_without_one(
    open_page: Any, tmp_path: Path
) -> None:
    corner = [[0.0, 0.0, 20.0], [100.0, 0.0, 20.0], [100.0, 100.0, 20.0]]
    sc = load_scenario("paper", {"leader.route": corner, "leader.turn_radius": 30.0,
                                 "obstacles": [], "simulation.duration": 8.0})  # fmt: skip
    run = simulate(sc, backend="numpy")
    p = open_page(write_replay(run, tmp_path / "route" / "replay.html", metrics={}))
    data = json.loads(p.page.inner_text("#replay-data"))
    path = np.array(data["route"]["path"])
    for view in ("view-top", "view-3d"):
        line, marks = p.page.evaluate(_ROUTE_TRACES, view)
        assert line["name"] == "route" and line["dash"] == "dash"
        assert np.column_stack([line["x"], line["y"]]) == pytest.approx(path[:, :2])
        assert marks["x"] == [0.0, 100.0, 100.0] and marks["y"] == [0.0, 0.0, 100.0]
        if view == "view-3d":
            assert line["z"] == pytest.approx(path[:, 2].tolist())
    # the top view (SVG) renders it: a dashed path in the route's colour
    style = p.page.eval_on_selector_all(
        "#view-top .scatterlayer .trace path.js-line",
        "els => els.filter((e) => e.getAttribute('d')).map((e) => [e.style.stroke,"
        " e.style.strokeDasharray])",
    )
    assert any(stroke == ROUTE_COLOR_RGB and dash for stroke, dash in style)
    assert "route (◇ waypoints)" in p.text("#legend")
    p.page.uncheck("#follow")  # the whole run: every waypoint in view
    p.page.wait_for_selector("#views[data-drawing='0']", timeout=30_000)
    shot = p.screenshot("route-corner")
    for view in ("#view-top", "#view-3d"):
        assert _route_pixels(shot, p.page.locator(view).bounding_box()) > 50
    p.assert_clean()
    # a page without a route (its data has no "route" key) draws none
    plain = simulate(load_scenario("paper", {"simulation.duration": 2.0}), backend="numpy")
    q = open_page(write_replay(plain, tmp_path / "plain" / "replay.html", metrics={}))
    assert "route" not in json.loads(q.page.inner_text("#replay-data"))
    for view in ("view-top", "view-3d"):
        assert q.page.evaluate(_ROUTE_TRACES, view) == []
    assert "route" not in q.text("#legend")
    shot = q.screenshot("route-none")
    for view in ("#view-top", "#view-3d"):
        assert _route_pixels(shot, q.page.locator(view).bounding_box()) == 0
    q.assert_clean()


_BODY_TRACES = """(id) => document.getElementById(id).data
  .filter((t) => (t.name || '').startsWith('body'))
  .map((t) => ({ name: t.name, x: t.x, y: t.y, z: t.z || null, color: t.line.color }))"""


def _coords(values: list[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _glyph_segments(p: np.ndarray, angles: np.ndarray, arm: float) -> np.ndarray:
    """The glyph of each UAV, ``(S, 3, 2, 3)``: arm b1, arm b2, thrust axis, each from → to (m),
    for positions ``p`` ``(S, 3)`` and roll, pitch, yaw ``angles`` ``(S, 3)`` rad, with
    ``R = Rz(ψ) Ry(θ) Rx(φ)`` computed here from scratch."""
    out = np.empty((len(p), 3, 2, 3))
    for s, (phi, theta, psi) in enumerate(angles.astype(float)):
        rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
        ry = np.array(
            [[np.cos(theta), 0, np.sin(theta)], [0, 1, 0], [-np.sin(theta), 0, np.cos(theta)]]
        )
        rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        r = rz @ ry @ rx
        b1, b2, b3 = r[:, 0], r[:, 1], r[:, 2]
        out[s] = [[p[s] - arm * b1, p[s] + arm * b1], [p[s] - arm * b2, p[s] + arm * b2],
                  [p[s], p[s] + 1.5 * arm * b3]]  # fmt: skip
    return out


def test_a_vehicle_with_an_attitude_shows_each_uavs_body(
    open_page: Any, tmp_path: Path, paper: tuple[Path, Any]
) -> None:
    """4 s of the paper flown by the thrust-limited model: in both views each UAV carries its
    arms and thrust axis, where its attitude puts them, and they turn with the slider."""
    overrides = {"simulation.duration": 4.0, "vehicle.model": "thrust-limited"}
    run = simulate(load_scenario("paper", overrides))
    p = open_page(write_replay(run, tmp_path / "tl" / "replay.html"))
    data = json.loads(p.page.inner_text("#replay-data"))
    n_f, n = len(data["t"]), len(data["uav_ids"])
    pos = np.frombuffer(base64.b64decode(data["position"]), "<f4").reshape(n_f, n, 3)
    ang = np.frombuffer(base64.b64decode(data["body"]["attitude"]), "<f4").reshape(n_f, n, 3)
    arm = data["body"]["arm"]
    assert f"body: arms (±{arm:.1f} m" in p.text("#legend")
    axes_at = {}
    for t in (1.0, 3.5):  # V-shape cruise, then inside the first single-file window
        p.slide_to(t)
        f = p.frame()
        want = _glyph_segments(pos[f].astype(float), ang[f], arm)
        (glyph3d,) = p.page.evaluate(_BODY_TRACES, "view-3d")
        assert glyph3d["name"] == "body orientation"
        got = np.stack([_coords(glyph3d[k]) for k in "xyz"], axis=-1).reshape(n, 3, 3, 3)
        assert np.isnan(got[:, :, 2]).all()  # segments apart
        assert got[:, :, :2] == pytest.approx(want, abs=1e-6)
        assert glyph3d["color"] == [c for col in data["uav_colors"]
                                    for c in [col] * 6 + ["#3a3a3a"] * 3]  # fmt: skip
        top = p.page.evaluate(_BODY_TRACES, "view-top")
        assert [g["name"] for g in top] == ["body arms"] * n + ["body thrust axis"]
        for s, g in enumerate(top[:n]):  # from above: x and y of each UAV's two arms
            xy = np.stack([_coords(g["x"]), _coords(g["y"])], axis=-1).reshape(2, 3, 2)
            assert xy[:, :2] == pytest.approx(want[s, :2, :, :2], abs=1e-6)
        axis = np.stack([_coords(top[n]["x"]), _coords(top[n]["y"])], axis=-1).reshape(n, 3, 2)
        assert axis[:, :2] == pytest.approx(want[:, 2, :, :2], abs=1e-6)
        # the live tilt: the largest acos(cos φ cos θ) of the frame
        tilt = np.degrees(np.arccos(np.cos(ang[f, :, 0].astype(float))
                                    * np.cos(ang[f, :, 1].astype(float))))  # fmt: skip
        assert p.text("#tilt") == f"{tilt.max():.1f}° (UAV {data['uav_ids'][tilt.argmax()]})"
        axes_at[t] = want[:, 2, 1] - want[:, 2, 0]  # each thrust axis, m
        p.screenshot(f"thrust-limited-body-{t:g}")
    # the glyphs moved with their UAVs and turned: the thrust axes point elsewhere
    turned = np.degrees(np.arccos(np.clip(np.sum(axes_at[1.0] * axes_at[3.5], axis=-1)
                                          / (1.5 * arm) ** 2, -1.0, 1.0)))  # fmt: skip
    assert turned.max() > 10.0
    p.assert_clean()
    # a point-mass page has no body traces and no tilt
    q = open_page(paper[0])
    for view in ("view-3d", "view-top"):
        assert q.page.evaluate(_BODY_TRACES, view) == []
    assert "tilt" not in q.text("#status") and "body" not in q.text("#legend")
    q.assert_clean()
