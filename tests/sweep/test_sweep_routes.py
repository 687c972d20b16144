"""Random routes in sweeps (the ``[route]`` table): each drawn route obeys its field, measured
from its waypoints (turn count, turn angles between consecutive legs, leg lengths, climbs,
the arc length against the rounded polyline of tests/route_reference.py); routes repeat per
seed and are refused clearly when they cannot be drawn; obstacle fields follow the route;
sweeps without a route keep their run ids; a small sweep gives the same metrics locally and on
Dask."""

from __future__ import annotations

import math
import textwrap
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import route_reference as ref
from uavform import ScenarioError, dump_scenario, load_scenario
from uavform.config.obstacles import BoxObstacle, CylinderObstacle, WallObstacle
from uavform.config.scenario import Scenario
from uavform.results.metrics import METRIC_DESCRIPTIONS
from uavform.sweep.engines import DaskEngine, Engine, LocalEngine
from uavform.sweep.generators import Canyon, Crossing, Forest, Urban, generate_obstacles
from uavform.sweep.placing import SAG
from uavform.sweep.routes import RouteField, draw_route
from uavform.sweep.runner import open_store, run_sweep
from uavform.sweep.spec import SweepPlan, load_sweep
from uavform.sweep.store import read_runs

TOL = 1e-9
HEADINGS = [(1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (-1.0, 0.0, 0.0)]


def _scenario(heading: tuple[float, float, float], turn_radius: float = 20.0) -> Scenario:
    return Scenario().with_overrides(
        {"leader.heading": list(heading), "leader.start": [5.0, -3.0, 30.0],
         "leader.turn_radius": turn_radius}
    )  # fmt: skip


def _in(value: float, pair: tuple[float, float]) -> bool:
    return pair[0] - TOL <= value <= pair[1] + TOL


FIELDS = {
    "both": RouteField(turns=(3, 3), angle=(20.0, 70.0), segment=(150.0, 250.0),
                       turn_radius=(20.0, 40.0)),
    "left-sharp": RouteField(turns=(1, 4), angle=(45.0, 120.0), side="left",
                             segment=(300.0, 400.0), turn_radius=(30.0, 30.0)),
    "alternate-climbing": RouteField(turns=(2, 5), angle=(10.0, 30.0), side="alternate",
                                     segment=(100.0, 200.0), climb=(-10.0, 15.0)),
    "right": RouteField(turns=(2, 2), angle=(60.0, 90.0), side="right", segment=(200.0, 300.0),
                        turn_radius=(50.0, 60.0)),
}  # fmt: skip


@pytest.mark.parametrize("heading", HEADINGS)
@pytest.mark.parametrize("field", FIELDS.values(), ids=FIELDS.keys())
def test_drawn_routes_obey_their_field(field: RouteField, heading: tuple[float, ...]) -> None:
    sc = _scenario(heading)  # type: ignore[arg-type]
    rng = np.random.default_rng(11)
    seen = set()
    for _ in range(25):
        route = draw_route(field, sc, rng)
        w = np.array(route.waypoints)
        n = len(w) - 2
        seen.add(n)
        assert route.turns == n and _in(n, field.turns)
        assert w[0] == pytest.approx(np.array(sc.leader.start), abs=TOL)
        legs = np.diff(w, axis=0)
        first = legs[0, :2] / np.linalg.norm(legs[0, :2])
        assert first == pytest.approx(np.array(heading[:2]), abs=1e-12)  # along the heading
        for leg in legs:
            assert _in(float(np.hypot(leg[0], leg[1])), field.segment)
            assert _in(float(leg[2]), field.climb)
        angles = np.degrees(ref.turns(w))
        for a in angles:
            assert _in(abs(float(a)), field.angle)
        signs = np.sign(angles)
        if field.side == "left":
            assert (signs > 0).all()
        elif field.side == "right":
            assert (signs < 0).all()
        elif field.side == "alternate":
            assert (signs[1:] == -signs[:-1]).all()
        radius = field.turn_radius or (sc.leader.turn_radius,) * 2
        assert _in(route.turn_radius, radius)
        flown = sc.with_overrides(
            {"leader.route": route.waypoints, "leader.turn_radius": route.turn_radius}
        )
        assert flown.leader.start == tuple(w[0]) and flown.leader.path is not None
        if field.climb == (0.0, 0.0):  # level: the rounded polyline's closed-form length
            parts = ref.pieces(w, route.turn_radius)
            assert route.length == pytest.approx(ref.length(parts), rel=1e-12)
    if field.turns[0] < field.turns[1]:
        assert len(seen) > 1  # the count is drawn


def test_sides_are_drawn_both_ways_with_both() -> None:
    field = FIELDS["both"]
    rng = np.random.default_rng(3)
    signs = np.concatenate([np.sign(ref.turns(np.array(draw_route(field, _scenario(
        HEADINGS[0]), rng).waypoints))) for _ in range(20)])  # fmt: skip
    assert (signs > 0).any() and (signs < 0).any()


def test_same_seed_same_route() -> None:
    field, sc = FIELDS["alternate-climbing"], _scenario(HEADINGS[1])
    a = draw_route(field, sc, np.random.default_rng(5))
    b = draw_route(field, sc, np.random.default_rng(5))
    c = draw_route(field, sc, np.random.default_rng(6))
    assert a == b and a != c


def test_the_run_radius_is_used_without_one_in_the_table() -> None:
    field = RouteField(turns=(2, 2), angle=(30.0, 40.0), segment=(200.0, 250.0))
    route = draw_route(field, _scenario(HEADINGS[0], turn_radius=55.0), np.random.default_rng(0))
    assert route.turn_radius == 55.0


# -- the sweep file ---------------------------------------------------------------------------
ROUTE = """
name = "study"
samples = 4
seed = 9
[route]
turns = [1, 3]
angle = [30.0, 80.0]
segment = [150.0, 250.0]
turn_radius = [30.0, 50.0]
"""


def _write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _errors(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    return info.value.lines


def test_a_sweep_flies_valid_routes_and_repeats(tmp_path: Path) -> None:
    plan = load_sweep(_write(tmp_path, ROUTE))
    again = load_sweep(_write(tmp_path, ROUTE, "again.toml"))
    other = load_sweep(_write(tmp_path, ROUTE.replace("seed = 9", "seed = 10"), "other.toml"))
    assert [r.toml for r in plan.runs] == [r.toml for r in again.runs]
    assert not {r.run_id for r in plan.runs} & {r.run_id for r in other.runs}
    for r in plan.runs:
        sc = r.scenario
        assert sc.leader.route is not None and len(sc.leader.route) - 2 == r.params["route.turns"]
        assert sc.leader.turn_radius == r.params["route.turn_radius"]
        assert r.params["route.length"] == pytest.approx(sc.leader.path.length)  # type: ignore[union-attr]
        assert load_scenario(_write(tmp_path, r.toml, f"{r.run_id}.toml")) == sc  # valid, whole
    assert len({r.scenario.leader.route for r in plan.runs}) == len(plan.runs)


def test_adding_a_route_changes_no_other_draw(tmp_path: Path) -> None:
    text = '[random]\n"control.kp" = { uniform = [4.0, 6.0] }\n'
    plain = load_sweep(_write(tmp_path, "samples = 4\n" + text, "plain.toml"))
    routed = load_sweep(_write(tmp_path, ROUTE.replace("seed = 9", "seed = 0") + text))
    assert [r.params["control.kp"] for r in plain.runs] == [
        r.params["control.kp"] for r in routed.runs
    ]


BAD = {
    "angle-zero": ("[route]\nangle = [0.0, 30.0]", "route.angle: must be [min, max] with 0 < min"),
    "angle-back": ("[route]\nangle = [30.0, 180.0]", "< 180 degrees (got [30.0, 180.0])"),
    "turns-negative": ("[route]\nturns = [-1, 2]", "route.turns: must be >= 0 (got [-1, 2])"),
    "segment-zero": ("[route]\nsegment = [0.0, 100.0]", "route.segment: must be > 0"),
    "unknown-key": ("[route]\nbends = [1, 2]", "route.bends: unknown key"),
    "legs-too-short": (
        "[route]\nangle = [90.0, 120.0]\nsegment = [50.0, 70.0]\nturn_radius = [40.0, 60.0]",
        "route: segment: max 70 m is too short for turns of 90° and radius 40 m (a leg needs "
        "80 m for the arcs at its ends)",
    ),
    "route-in-grid": (
        '[route]\n[grid]\n"leader.route" = [[[0.0, 0.0, 20.0], [100.0, 0.0, 20.0]]]',
        'grid."leader.route": is drawn by [route] for each run',
    ),
    "radius-in-random": (
        '[route]\nturn_radius = [30.0, 40.0]\n[random]\n"leader.turn_radius" = '
        "{ uniform = [20.0, 30.0] }",
        'random."leader.turn_radius": is drawn by [route] for each run',
    ),
}


@pytest.mark.parametrize("text, expected", BAD.values(), ids=BAD.keys())
def test_bad_route_table_names_the_field(tmp_path: Path, text: str, expected: str) -> None:
    lines = _errors(_write(tmp_path, text))
    assert any(expected in line for line in lines), lines


def test_a_route_that_cannot_be_drawn_refuses_the_sweep(tmp_path: Path) -> None:
    text = (
        '[set]\n"leader.turn_radius" = 200.0\n'
        "[route]\nangle = [60.0, 90.0]\nsegment = [100.0, 150.0]"
    )
    (line,) = _errors(_write(tmp_path, text))
    assert "study.toml: route: cannot draw a route of" in line
    assert "turns of radius 200 m in 1000 tries" in line and "lengthen segment" in line


def test_a_grid_over_the_turn_radius_reaches_the_routes(tmp_path: Path) -> None:
    text = '[grid]\n"leader.turn_radius" = [25.0, 45.0]\n[route]\nsegment = [200.0, 300.0]'
    plan = load_sweep(_write(tmp_path, text))
    assert [r.scenario.leader.turn_radius for r in plan.runs] == [25.0, 45.0]


# -- obstacle fields along a route --------------------------------------------------------------
def _routed(seed: int, field: RouteField) -> Scenario:
    sc = _scenario(HEADINGS[1])
    route = draw_route(field, sc, np.random.default_rng(seed))
    return sc.with_overrides(
        {"leader.route": route.waypoints, "leader.turn_radius": route.turn_radius}
    )


def _reference(sc: Scenario, beyond: float = 2000.0) -> list[ref.Line | ref.Arc]:
    assert sc.leader.route is not None
    return ref.pieces(np.array(sc.leader.route), sc.leader.turn_radius, beyond)


TURNING = RouteField(turns=(2, 3), angle=(40.0, 80.0), segment=(150.0, 250.0),
                     turn_radius=(60.0, 80.0))  # fmt: skip


def _far_from_the_heading(sc: Scenario, xy: np.ndarray) -> np.ndarray:
    """Distance m of ``xy`` ``(N, 2)`` to the straight line along the start heading."""
    fx, fy, _ = sc.leader.heading
    rel = xy - np.array(sc.leader.start[:2])
    return np.asarray(np.abs(rel @ np.array([-fy, fx])))


def test_a_forest_follows_the_route() -> None:
    field = Forest(generator="forest", shape="cylinder", count=(15, 25), radius=(2.0, 3.0),
                   region=((60.0, -30.0), (700.0, 30.0)), margin=5.0)  # fmt: skip
    off_line = 0
    for seed in range(6):
        sc = _routed(seed, TURNING)
        obs = generate_obstacles(field, sc, np.random.default_rng(seed))
        assert all(isinstance(o, CylinderObstacle) for o in obs) and 15 <= len(obs) <= 25
        xy = np.array([o.center[:2] for o in obs])
        assert (ref.distance(xy, _reference(sc)) <= 30.0 + 1e-6).all()  # within the region's span
        starts = np.array(sc.start_positions())
        for o in obs:
            gap = np.hypot(*(starts[:, :2] - o.center[:2]).T) - o.radius  # type: ignore[union-attr]
            assert gap.min() >= 5.0 - TOL
        off_line += int((_far_from_the_heading(sc, xy) > 60.0).sum())
    assert off_line > 0  # placed along the turns, not along the start heading


def test_canyon_walls_run_parallel_to_the_route() -> None:
    field = Canyon(generator="canyon", width=(30.0, 30.0), thickness=(2.0, 2.0), bends=(0, 0),
                   length=(500.0, 600.0), start=(60.0, 80.0), route_clearance=3.0)  # fmt: skip
    for seed in range(4):
        sc = _routed(seed, TURNING)
        parts = _reference(sc)
        walls = generate_obstacles(field, sc, np.random.default_rng(seed))
        assert len(walls) == 2 and all(isinstance(w, WallObstacle) for w in walls)
        for wall in walls:
            assert isinstance(wall, WallObstacle)
            pts = np.array(wall.points)
            assert ref.distance(pts, parts) == pytest.approx(16.0, abs=1e-6)  # (30 + 2) / 2
            mids = (pts[1:] + pts[:-1]) / 2
            d = ref.distance(mids, parts)
            assert (np.abs(d - 16.0) <= SAG + 1e-6).all()  # a chord sags towards the centre
            bent = _far_from_the_heading(sc, pts) > 60.0
            assert bent.any()  # the wall turns with the route
        left, right = (np.array(w.points) for w in walls)  # type: ignore[union-attr]
        assert ref.distance(left, ref.pieces(right, 1e-9)).min() >= 30.0  # never narrower


def test_urban_buildings_keep_out_of_the_street_along_a_route() -> None:
    field = Urban(generator="urban", blocks=(4, 6), rows=(1, 2), street=(30.0, 30.0),
                  start=(60.0, 80.0), margin=5.0)  # fmt: skip
    kept = 0
    for seed in range(4):
        sc = _routed(seed, TURNING)
        parts = _reference(sc)
        boxes = generate_obstacles(field, sc, np.random.default_rng(seed))
        assert all(isinstance(b, BoxObstacle) for b in boxes)
        for b in boxes:
            assert isinstance(b, BoxObstacle)
            psi = math.radians(b.yaw)
            u = np.array([math.cos(psi), math.sin(psi)])
            v = np.array([-math.sin(psi), math.cos(psi)])
            lx, ly = b.size[0] / 2, b.size[1] / 2
            # the footprint, sampled densely on its edges
            s = np.linspace(-1.0, 1.0, 201)[:, None]
            c = np.array(b.center[:2])
            edges = np.concatenate([c + s * lx * u + sy * ly * v for sy in (-1, 1)]
                                   + [c + sx * lx * u + s * ly * v for sx in (-1, 1)])  # fmt: skip
            # the generator samples the path every 0.5 m: within 0.5² / (8 · 15) m of exact
            assert ref.distance(edges, parts).min() >= 15.0 - 0.01
        kept += len(boxes)
    assert kept > 0


def test_crossings_cross_the_route_at_right_angles_after_its_turns() -> None:
    field = Crossing(generator="crossing", count=(3, 3), distance=(300.0, 500.0),
                     ahead=(20.0, 40.0), speed=(5.0, 10.0))  # fmt: skip
    sc = _routed(1, RouteField(turns=(1, 1), angle=(60.0, 80.0), segment=(200.0, 250.0),
                               turn_radius=(40.0, 40.0)))  # fmt: skip
    w = np.array(sc.leader.route)  # type: ignore[arg-type]
    after = np.array([math.cos(ref.headings(w)[-1]), math.sin(ref.headings(w)[-1])])
    for ob in generate_obstacles(field, sc, np.random.default_rng(2)):
        v = np.array(ob.velocity)
        assert v[2] == 0.0 and _in(float(np.linalg.norm(v)), (5.0, 10.0))
        # 300-500 m along: past the turn (its arc ends before 273 m), on the last leg
        assert abs(float(v[:2] @ after)) < 1e-9  # across the last leg, not the first
        t = np.linspace(0.0, 200.0, 200_001)
        track = np.array(ob.center[:2]) + t[:, None] * v[:2]
        assert ref.distance(track, _reference(sc)).min() < 1e-2  # it crosses the route


# -- sweeps without a route -----------------------------------------------------------------------
#: Fingerprints (sha256 of the ordered run ids) of small sweeps of every structure: a sweep
#: without a route keeps its ids (and so its stored databases resume). First measured at e90b037,
#: before routes reached the sweeps; re-measured on f7d7624 (the tree before the [vehicle]
#: section) with numpy 2.4.6, pydantic 2.13.4 and tomli-w 1.2.0, because the e90b037 values no
#: longer match on f7d7624 itself with these libraries: the ids follow the libraries' random
#: streams and text, so a database resumes only under the versions that made it.
STRAIGHT = {
    "canyon": ('generator = "canyon"\nbends = [1, 2]\nbend = [0.0, 3.0]',
               "4ce38293e0a4044a06043535af43871a7b48532c71cce3e9b60aeca6900a17d9"),
    "urban": ('generator = "urban"\norientation = "across"',
              "2f5d2c0231c6a8a3757f9a7b844dd41674b2af163fca6a7bf8c2b2267fb90645"),
    "crossing": ('generator = "crossing"\ncount = [1, 3]\nshape = "cylinder"',
                 "22a4c26cd72cb181388e3b7595a74c0ade2ec9db0b7109b656b980ea5f5a6374"),
    "gap-walls": ('generator = "gap"\nshape = "wall"\ncount = [1, 2]',
                  "d75c443e8221cce46c1276ddd4275921c95c92959f0b8e60744eade1bcbf712b"),
    "forest": ('generator = "forest"\nshape = "cylinder"\nmin_gap = 5.0',
               "8e2747b236458072dbd93ac019d0112adc9ee8a97057f7c0008bead1988f92d2"),
}  # fmt: skip


@pytest.mark.parametrize("name", STRAIGHT)
def test_sweeps_without_a_route_keep_their_run_ids(tmp_path: Path, name: str) -> None:
    table, want = STRAIGHT[name]
    text = f'samples = 5\nseed = 4\n[set]\n"leader.heading" = [0.6, 0.8, 0.0]\n[obstacles]\n{table}'
    assert load_sweep(_write(tmp_path, text)).fingerprint == want


# -- local and Dask ------------------------------------------------------------------------------
SMALL = """
name = "routes"
base = "narrow-passage"
samples = 2
seed = 4
[set]
"simulation.duration" = 12.0
[route]
turns = [1, 2]
angle = [40.0, 70.0]
segment = [120.0, 160.0]
turn_radius = [40.0, 50.0]
[obstacles]
generator = "forest"
shape = "cylinder"
count = [6, 8]
radius = [1.5, 2.5]
min_gap = 10.0
region = [[80.0, -40.0], [300.0, 40.0]]
"""


def _table(plan: SweepPlan, db: Path, engine: Engine) -> dict[str, dict[str, Any]]:
    with engine, open_store(plan, db) as store:
        result = run_sweep(plan, store, engine, batch_size=1, backend="auto")
    assert (result.tally.done, result.tally.failed) == (2, 0)
    rows = read_runs(db)
    assert {r["scenario"] for r in rows} == {r.toml for r in plan.runs}
    return {r["run_id"]: {k: r[k] for k in METRIC_DESCRIPTIONS} for r in rows}


def test_a_route_sweep_gives_the_same_metrics_locally_and_on_dask(tmp_path: Path) -> None:
    plan = load_sweep(_write(tmp_path, SMALL))
    for run in plan.runs:
        assert tomllib.loads(run.toml)["leader"]["route"] == [
            list(p)
            for p in run.scenario.leader.route  # type: ignore[union-attr]
        ]
    local = _table(plan, tmp_path / "local.sqlite", LocalEngine(2))
    assert _table(plan, tmp_path / "dask.sqlite", DaskEngine(None, 2)) == local
    assert dump_scenario(plan.runs[0].scenario) == plan.runs[0].toml
