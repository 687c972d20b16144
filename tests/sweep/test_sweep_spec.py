"""Sweep files: validation messages, expansion, seeds and the obstacle generators."""

from __future__ import annotations

import hashlib
import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from uavform import ScenarioError, dump_scenario, load_scenario
from uavform.config.scenario import Scenario
from uavform.sweep.generators import Corridor, Forest, Gap, generate_obstacles
from uavform.sweep.spec import load_sweep

FOREST = """
[obstacles]
generator = "forest"
count = [3, 6]
radius = [3.0, 6.0]
region = [[60.0, -40.0], [300.0, 40.0]]
"""


def _write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _errors(path: Path) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    assert info.value.lines
    return info.value.lines


# -- validation: every problem one line, naming file, field and rule ---------------------------
BAD = {
    "unknown-top-key": ("seeds = 3", ["study.toml: seeds: unknown key"]),
    "samples-zero": ("samples = 0", ["study.toml: samples: must be >= 1 (got 0)"]),
    "seed-float": ("seed = 1.5", ["study.toml: seed: must be an integer"]),
    "grid-empty": ('[grid]\n"control.kp" = []', ['grid."control.kp": must not be empty']),
    "grid-not-array": ('[grid]\n"control.kp" = 4.0', ['grid."control.kp": must be an array']),
    "unknown-distribution": (
        '[random]\n"control.kp" = { gauss = [1.0, 2.0] }',
        ['random."control.kp": must be a table with exactly one of uniform'],
    ),
    "two-distributions": (
        '[random]\n"control.kp" = { uniform = [1.0, 2.0], choice = [1.0] }',
        ['random."control.kp": must be a table with exactly one of'],
    ),
    "uniform-reversed": (
        '[random]\n"control.kp" = { uniform = [6.0, 4.0] }',
        ['random."control.kp".uniform: must be [min, max] with min <= max (got [6.0, 4.0])'],
    ),
    "uniform-short": (
        '[random]\n"control.kp" = { uniform = [6.0] }',
        ['random."control.kp".uniform.1: is required'],
    ),
    "normal-extra-key": (
        '[random]\n"control.kp" = { normal = [5.0, 1.0], clip = [1.0, 9.0] }',
        ['random."control.kp".clip: unknown key'],
    ),
    "loguniform-zero": (
        '[random]\n"control.k_obs" = { loguniform = [0.0, 10.0] }',
        ['random."control.k_obs".loguniform: must be [min, max] with min > 0'],
    ),
    "generator-unknown": (
        '[obstacles]\ngenerator = "woods"',
        [
            "obstacles.generator: must be one of 'forest', 'corridor', 'gap', 'urban', 'canyon', "
            "'crossing' (got 'woods')"
        ],
    ),
    "generator-missing": ("[obstacles]\ncount = [1, 2]", ["study.toml: obstacles.generator:"]),
    "region-reversed": (
        '[obstacles]\ngenerator = "forest"\nregion = [[300.0, 0.0], [100.0, 10.0]]',
        ["obstacles.region: must be [[forward_min, left_min], [forward_max, left_max]]"],
    ),
    "width-on-forest": (
        '[obstacles]\ngenerator = "forest"\nwidth = [10.0, 20.0]',
        ["study.toml: obstacles.width: unknown key"],
    ),
    "count-negative": (
        '[obstacles]\ngenerator = "gap"\ncount = [-1, 2]',
        ["study.toml: obstacles.count: must be >= 0"],
    ),
    "height-on-sphere-forest": (
        '[obstacles]\ngenerator = "forest"\nheight = [10.0, 20.0]',
        ['obstacles.height: is only for shape = "cylinder" (got shape = "sphere")'],
    ),
    "up-on-cylinders": (
        '[obstacles]\ngenerator = "forest"\nshape = "cylinder"\nup = [1.0, 2.0]',
        ["obstacles.shape: up is only for spheres (got up = [1.0, 2.0])"],
    ),
    "radius-on-wall-gap": (
        '[obstacles]\ngenerator = "gap"\nradius = [1.0, 2.0]\nshape = "wall"',
        ["obstacles.shape: radius is only for spheres (got radius = [1.0, 2.0])"],
    ),
    "span-on-sphere-gap": (
        '[obstacles]\ngenerator = "gap"\nspan = [10.0, 20.0]',
        ['obstacles.span: is only for shape = "wall" (got shape = "sphere")'],
    ),
    "unknown-shape": (
        '[obstacles]\ngenerator = "forest"\nshape = "box"',
        ["obstacles.shape: "],
    ),
    "urban-no-blocks": (
        '[obstacles]\ngenerator = "urban"\nblocks = [0, 2]',
        ["obstacles.blocks: must be >= 1 (got [0, 2])"],
    ),
    "urban-orientation": (
        '[obstacles]\ngenerator = "urban"\norientation = "diagonal"',
        ["obstacles.orientation: "],
    ),
    "urban-street-zero": (
        '[obstacles]\ngenerator = "urban"\nstreet = [0.0, 10.0]',
        ["obstacles.street: must be > 0 (got [0.0, 10.0])"],
    ),
    "canyon-bend-too-sharp": (
        '[obstacles]\ngenerator = "canyon"\nbend = [10.0, 120.0]',
        ["obstacles.bend: must be within [0, 90] degrees (got [10.0, 120.0])"],
    ),
    "canyon-length-reversed": (
        '[obstacles]\ngenerator = "canyon"\nlength = [300.0, 100.0]',
        ["obstacles.length: must be [min, max] with min <= max (got [300.0, 100.0])"],
    ),
    "canyon-clearance-negative": (
        '[obstacles]\ngenerator = "canyon"\nroute_clearance = -1.0',
        ["obstacles.route_clearance: must be >= 0"],
    ),
    "crossing-speed-zero": (
        '[obstacles]\ngenerator = "crossing"\nspeed = [0.0, 5.0]',
        ["obstacles.speed: must be > 0 (got [0.0, 5.0])"],
    ),
    "crossing-before-start": (
        '[obstacles]\ngenerator = "crossing"\ndistance = [50.0, 100.0]',
        ["obstacles.ahead: max must be < distance min (50), or an obstacle would have crossed"],
    ),
    "crossing-height-on-sphere": (
        '[obstacles]\ngenerator = "crossing"\nheight = [10.0, 20.0]',
        ['obstacles.height: is only for shape = "cylinder"'],
    ),
    "crossing-up-on-cylinder": (
        '[obstacles]\ngenerator = "crossing"\nshape = "cylinder"\nup = [0.0, 5.0]',
        ["obstacles.up: up is only for spheres (got up = [0.0, 5.0])"],
    ),
    "key-twice": (
        '[grid]\n"control.kp" = [4.0]\n[random]\n"control.kp" = { uniform = [4.0, 5.0] }',
        ['random."control.kp": is also given in [grid]'],
    ),
    "reserved-key": (
        '[grid]\n"name" = ["a", "b"]',
        ["grid.name: is set by the sweep for each run"],
    ),
}


@pytest.mark.parametrize("text, expected", BAD.values(), ids=BAD.keys())
def test_bad_sweep_file_names_the_field(tmp_path: Path, text: str, expected: list[str]) -> None:
    lines = _errors(_write(tmp_path, text))
    assert all(line.startswith("error: ") for line in lines)
    for want in expected:
        assert any(want in line for line in lines), (want, lines)


def test_every_problem_is_reported_at_once(tmp_path: Path) -> None:
    lines = _errors(_write(tmp_path, 'samples = 0\nseedx = 1\n[grid]\n"control.kp" = []'))
    assert len(lines) == 3


def test_not_toml_missing_file_and_bad_base(tmp_path: Path) -> None:
    assert "not valid TOML" in _errors(_write(tmp_path, "samples = = 1"))[0]
    assert _errors(tmp_path / "nope.toml") == [
        f"error: {tmp_path / 'nope.toml'}: no such sweep file"
    ]
    lines = _errors(_write(tmp_path, 'base = "no-such-scenario"'))
    assert "no-such-scenario: no such file or built-in scenario" in lines[0]


def test_grid_values_are_validated_by_the_scenario_rules(tmp_path: Path) -> None:
    lines = _errors(_write(tmp_path, '[grid]\n"control.kp" = [4.0, -1.0]\n"control.kpp" = [1.0]'))
    assert any('grid."control.kp": must be > 0 (got -1.0)' in line for line in lines), lines
    assert any('grid."control.kpp": unknown key' in line for line in lines), lines


def test_set_values_are_validated(tmp_path: Path) -> None:
    lines = _errors(_write(tmp_path, '[set]\n"simulation.dt" = -0.01'))
    assert 'set."simulation.dt": must be > 0 (got -0.01)' in lines[0]


def test_an_invalid_draw_refuses_the_sweep_naming_the_field(tmp_path: Path) -> None:
    text = 'samples = 40\n[random]\n"control.kp" = { normal = [0.5, 1.0] }'
    lines = _errors(_write(tmp_path, text))
    assert len(lines) == 1, lines  # the same rule broken by many runs is one line
    assert 'random."control.kp": must be > 0' in lines[0]
    assert "(run " in lines[0] and "more like it" in lines[0]
    # truncating the normal makes the same study valid
    ok = _write(tmp_path, text.replace("}", ", truncate = [0.1, 3.0] }"), "ok.toml")
    assert all(r.scenario.control.kp >= 0.1 for r in load_sweep(ok).runs)


def test_a_cross_field_rule_names_the_random_key(tmp_path: Path) -> None:
    lines = _errors(_write(tmp_path, '[random]\n"control.speed_max" = { uniform = [15.0, 20.0] }'))
    assert (
        lines[0].startswith("error: ")
        and 'random."control.speed_max": leader.speed_ref' in lines[0]
    )


def test_an_impossible_obstacle_field_is_refused(tmp_path: Path) -> None:
    text = """
        [obstacles]
        generator = "forest"
        count = [20, 20]
        radius = [30.0, 30.0]
        region = [[-20.0, -10.0], [0.0, 10.0]]
    """
    lines = _errors(_write(tmp_path, text))
    assert "study.toml: obstacles: cannot place sphere 1 of 20" in lines[0]


# -- expansion --------------------------------------------------------------------------------
STUDY = (
    """
    base = "paper"
    samples = 3
    seed = 7
    [set]
    "simulation.duration" = 2.0
    [grid]
    "control.kp" = [4.0, 6.0]
    "control.kv" = [5.0, 7.0]
    [random]
    "leader.speed_ref" = { uniform = [20.0, 30.0] }
    "control.d_min" = { choice = [0.3, 0.5, 1.0] }
"""
    + FOREST
)


def test_runs_are_grid_points_times_samples_in_index_order(tmp_path: Path) -> None:
    plan = load_sweep(_write(tmp_path, STUDY))
    assert len(plan.runs) == 12 and len(plan.grid_points) == 4
    assert plan.grid_points[1] == {"control.kp": 4.0, "control.kv": 7.0}  # last key fastest
    for r in plan.runs:
        assert r.index == r.grid_point * 3 + r.sample
        sc = r.scenario
        assert (sc.control.kp, sc.control.kv) == tuple(plan.grid_points[r.grid_point].values())
        assert 20.0 <= sc.leader.speed_ref <= 30.0 and sc.control.d_min in (0.3, 0.5, 1.0)
        assert sc.simulation.duration == 2.0 and 3 <= len(sc.obstacles) <= 6
        assert r.params["obstacles.count"] == len(sc.obstacles)
        assert r.params["leader.speed_ref"] == sc.leader.speed_ref
        assert sc.name == f"study-{r.index}"


def test_run_id_is_the_hash_of_the_resolved_scenario(tmp_path: Path) -> None:
    for r in load_sweep(_write(tmp_path, STUDY)).runs:
        assert r.run_id == hashlib.sha256(r.toml.encode()).hexdigest()[:16]
        assert r.toml == dump_scenario(r.scenario)
        path = tmp_path / f"{r.run_id}.toml"
        path.write_text(r.toml, encoding="utf-8")
        assert load_scenario(path) == r.scenario  # the stored TOML reruns this very scenario


def test_the_same_file_gives_the_same_runs(tmp_path: Path) -> None:
    a = load_sweep(_write(tmp_path, STUDY))
    again = load_sweep(tmp_path / "study.toml")
    assert [r.toml for r in again.runs] == [r.toml for r in a.runs]
    assert again.fingerprint == a.fingerprint
    # the runs depend on what the file says, not on its name or comments
    b = load_sweep(_write(tmp_path, '# a copy\nname = "study"\n' + STUDY, "copy.toml"))
    assert [r.run_id for r in b.runs] == [r.run_id for r in a.runs]


def test_another_seed_gives_other_draws(tmp_path: Path) -> None:
    a = load_sweep(_write(tmp_path, STUDY))
    b = load_sweep(_write(tmp_path, STUDY.replace("seed = 7", "seed = 8")))
    assert not {r.run_id for r in a.runs} & {r.run_id for r in b.runs}


def _obstacles(sc: Scenario) -> list[tuple[tuple[float, float, float], float]]:
    return [(o.center, o.radius) for o in sc.obstacles]


def test_paired_sweeps_share_draws_across_grid_points(tmp_path: Path) -> None:
    unpaired = load_sweep(_write(tmp_path, STUDY)).runs
    paired = load_sweep(_write(tmp_path, "paired = true\n" + STUDY, "p.toml")).runs
    for s in range(3):
        same = [r for r in paired if r.sample == s]
        assert len({str(_obstacles(r.scenario)) for r in same}) == 1
        assert len({r.scenario.leader.speed_ref for r in same}) == 1
        assert len({r.scenario.simulation.seed for r in same}) == 1
        other = [r for r in unpaired if r.sample == s]
        assert len({str(_obstacles(r.scenario)) for r in other}) == 4


def test_each_field_draws_from_its_own_stream(tmp_path: Path) -> None:
    a = load_sweep(_write(tmp_path, STUDY)).runs
    extra = STUDY.replace("[random]", '[random]\n"control.k_col" = { loguniform = [100.0, 900.0] }')
    b = load_sweep(_write(tmp_path, extra, "b.toml")).runs
    for ra, rb in zip(a, b, strict=True):
        assert _obstacles(ra.scenario) == _obstacles(rb.scenario)
        assert ra.scenario.leader.speed_ref == rb.scenario.leader.speed_ref
        assert 100.0 <= rb.scenario.control.k_col <= 900.0


def test_integers_and_choice_of_vectors(tmp_path: Path) -> None:
    text = """
        samples = 20
        [random]
        "simulation.seed" = { integers = [3, 5] }
        "leader.heading" = { choice = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }
    """
    runs = load_sweep(_write(tmp_path, text)).runs
    assert {r.scenario.simulation.seed for r in runs} <= {3, 4, 5}
    assert {r.scenario.leader.heading for r in runs} == {(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)}


def test_base_path_is_relative_to_the_sweep_file(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.toml").write_text("[control]\nkp = 3.5\n", encoding="utf-8")
    plan = load_sweep(_write(tmp_path / "sub", 'base = "mine.toml"\nsamples = 2'))
    assert all(r.scenario.control.kp == 3.5 for r in plan.runs)


def test_keep_base_adds_to_the_base_obstacles(tmp_path: Path) -> None:
    base = load_scenario("paper")
    text = FOREST.replace('"forest"', '"forest"\nkeep_base = true\nmargin = 0.0')
    plan = load_sweep(_write(tmp_path, "samples = 2\n" + text))
    for r in plan.runs:
        assert _obstacles(r.scenario)[: len(base.obstacles)] == _obstacles(base)


# -- the generators ---------------------------------------------------------------------------
def _scenario(heading: tuple[float, float, float]) -> Scenario:
    return Scenario().with_overrides(
        {"leader.heading": list(heading), "leader.start": [5.0, -3.0, 30.0]}
    )


def _leader_frame_coords(sc: Scenario, center: tuple[float, float, float]) -> np.ndarray:
    d_f, d_r, d_u = (np.asarray(v) for v in sc.leader_frame())
    rel = np.asarray(center) - np.asarray(sc.leader.start)
    return np.array([rel @ d_f, rel @ d_r, rel @ d_u])


FIELDS = {
    "forest": Forest(
        generator="forest",
        count=(4, 12),
        radius=(2.0, 9.0),
        margin=6.0,
        region=((-40.0, -40.0), (200.0, 40.0)),
    ),
    "forest-gap": Forest(generator="forest", count=(6, 6), min_gap=4.0),
    "corridor": Corridor(
        generator="corridor",
        count=(6, 11),
        width=(12.0, 20.0),
        region=((-50.0, -5.0), (300.0, 5.0)),
        margin=3.0,
    ),
    "gap": Gap(
        generator="gap",
        count=(1, 3),
        width=(8.0, 14.0),
        up=(-2.0, 2.0),
        region=((0.0, -10.0), (300.0, 10.0)),
    ),
}


@pytest.mark.parametrize("field", FIELDS.values(), ids=FIELDS.keys())
@pytest.mark.parametrize("heading", [(1.0, 0.0, 0.0), (0.6, 0.8, 0.0), (-1.0, 0.0, 0.0)])
def test_generators_respect_their_rules_and_the_starts(
    field: Forest | Corridor | Gap, heading: tuple[float, float, float]
) -> None:
    sc = _scenario(heading)
    starts = np.asarray(sc.start_positions())
    rng = np.random.default_rng(0)
    (f0, l0), (f1, l1) = field.region
    for _ in range(25):
        obs = generate_obstacles(field, sc, rng)
        lo, hi = field.count
        assert lo * (1 + isinstance(field, Gap)) <= len(obs) <= hi * (1 + isinstance(field, Gap))
        for o in obs:
            assert field.radius[0] <= o.radius <= field.radius[1]
            surface = np.linalg.norm(starts - np.asarray(o.center), axis=1) - o.radius
            assert surface.min() >= field.margin - 1e-9
            f, left, up = _leader_frame_coords(sc, o.center)
            assert f0 - 1e-9 <= f <= f1 + 1e-9 and field.up[0] - 1e-9 <= up <= field.up[1] + 1e-9
            if isinstance(field, Forest):
                assert l0 - 1e-9 <= left <= l1 + 1e-9
        if isinstance(field, Forest) and field.min_gap is not None:
            for i, a in enumerate(obs):
                for b in obs[:i]:
                    gap = math.dist(a.center, b.center) - a.radius - b.radius
                    assert gap >= field.min_gap - 1e-9
        if isinstance(field, Gap):  # each gate: two spheres, free width inside the range
            for a, b in zip(obs[::2], obs[1::2], strict=True):
                la = _leader_frame_coords(sc, a.center)[1] - a.radius
                lb = _leader_frame_coords(sc, b.center)[1] + b.radius
                assert field.width[0] - 1e-9 <= la - lb <= field.width[1] + 1e-9
        Scenario.model_validate(  # and the result is a valid scenario
            {**tomllib.loads(dump_scenario(sc)), "obstacles": [o.model_dump() for o in obs]}
        )
