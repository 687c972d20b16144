"""The ``[[obstacles]]`` shapes of a scenario file: defaults, refusals naming the field, the
start-inside check, parts, and dump → load."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from uavform.config.obstacle_batch import ObstacleParams
from uavform.config.obstacles import PRISM, SPHERE, BoxObstacle, SphereObstacle
from uavform.config.scenario import ScenarioError, dump_scenario, load_scenario

CYLINDER = 'shape = "cylinder"\ncenter = [300, 60, 20]\nradius = 4\nheight = 40\n'
BOX = 'shape = "box"\ncenter = [300, -60, 20]\nsize = [40, 20, 60]\nyaw = 30\n'
WALL = (
    'shape = "wall"\npoints = [[200, 40], [400, 40], [450, 80]]\nthickness = 2\nbottom = 0\n'
    "top = 50\n"
)


def _load(tmp_path: Path, *entries: str) -> object:
    text = "".join(f"[[obstacles]]\n{e}" for e in entries)
    path = tmp_path / "shapes.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def _refusal(tmp_path: Path, *entries: str) -> list[str]:
    with pytest.raises(ScenarioError) as err:
        _load(tmp_path, *entries)
    return err.value.lines


def test_an_entry_without_shape_is_a_sphere(tmp_path: Path) -> None:
    sc = _load(tmp_path, "center = [100, 0, 20]\nradius = 5\n")
    (ob,) = sc.obstacles  # type: ignore[attr-defined]
    assert isinstance(ob, SphereObstacle) and ob.velocity == (0.0, 0.0, 0.0)


def test_every_shape_loads_and_round_trips(tmp_path: Path) -> None:
    moving = "center = [500, 0, 20]\nradius = 3\nvelocity = [0, 2, 0]\n"
    sc = _load(tmp_path, CYLINDER, BOX, WALL, moving)
    assert [o.shape for o in sc.obstacles] == ["cylinder", "box", "wall", "sphere"]  # type: ignore[attr-defined]
    text = dump_scenario(sc)  # type: ignore[arg-type]
    path = tmp_path / "resolved.toml"
    path.write_text(text, encoding="utf-8")
    assert load_scenario(path) == sc
    dumped = tomllib.loads(text)["obstacles"]
    assert dumped[3] == {"center": [500.0, 0.0, 20.0], "radius": 3.0, "velocity": [0.0, 2.0, 0.0]}
    assert "velocity" not in dumped[0] and dumped[0]["shape"] == "cylinder"


def test_a_static_sphere_dumps_as_before_shapes_existed() -> None:
    data = tomllib.loads(dump_scenario(load_scenario("paper")))
    assert all(set(o) == {"center", "radius"} for o in data["obstacles"])


@pytest.mark.parametrize(
    ("entry", "field", "rule"),
    [
        ('shape = "cone"\ncenter = [1, 2, 3]\n', "obstacles.0.shape",
         "must be one of sphere, cylinder, box, wall"),
        (CYLINDER.replace("radius = 4", "radius = 0"), "obstacles.0.radius", "must be > 0"),
        (CYLINDER.replace("height = 40", "height = -1"), "obstacles.0.height", "must be > 0"),
        (BOX.replace("[40, 20, 60]", "[40, 0, 60]"), "obstacles.0.size.1", "must be > 0"),
        (WALL.replace("thickness = 2", "thickness = 0"), "obstacles.0.thickness", "must be > 0"),
        (WALL.replace("[[200, 40], [400, 40], [450, 80]]", "[[200, 40]]"), "obstacles.0.points",
         "must have at least 2 items"),
        (WALL.replace("[400, 40], [450, 80]", "[200, 40], [450, 80]"), "obstacles.0.points",
         "points 0 and 1 must differ"),
        (WALL.replace("top = 50", "top = 0"), "obstacles.0.top", "must be > bottom (0)"),
        (CYLINDER + "velocity = [1, 2]\n", "obstacles.0.velocity", "must have 3 items"),
        (BOX + "radius = 3\n", "obstacles.0.radius", ""),
    ],
    ids=["shape", "radius", "height", "size", "thickness", "points", "repeated", "top",
         "velocity", "unknown key"],
)  # fmt: skip
def test_bad_shapes_are_refused_naming_the_field(
    tmp_path: Path, entry: str, field: str, rule: str
) -> None:
    lines = _refusal(tmp_path, entry)
    assert any(f": {field}: {rule}" in line for line in lines), lines


@pytest.mark.parametrize(
    "entry",
    [
        'shape = "cylinder"\ncenter = [-15, 15, 0]\nradius = 1\nheight = 40.1\n',  # UAV 1's column
        'shape = "box"\ncenter = [0, 0, 20]\nsize = [4, 4, 4]\n',  # around the leader
        'shape = "wall"\npoints = [[-40, -30], [-20, -40]]\nthickness = 22\nbottom = 0\ntop = 30\n',
    ],
    ids=["cylinder", "box", "wall"],
)
def test_a_uav_starting_inside_any_shape_is_refused(tmp_path: Path, entry: str) -> None:
    lines = _refusal(tmp_path, entry)
    assert any("obstacles.0: UAV" in line and "must not start inside" in line for line in lines)


def test_a_cylinder_just_short_of_a_uav_is_accepted(tmp_path: Path) -> None:
    _load(tmp_path, 'shape = "cylinder"\ncenter = [-15, 15, 0]\nradius = 1\nheight = 39.9\n')


def test_parts_of_each_shape() -> None:
    sc = load_scenario("paper")
    assert sc.obstacles[0].parts()[0].kind == SPHERE  # type: ignore[union-attr]
    box = BoxObstacle(shape="box", center=(1.0, 2.0, 3.0), size=(4.0, 6.0, 8.0), yaw=90.0)
    (part,) = box.parts()
    assert part.kind == PRISM and part.radius == 0.0 and part.half == (2.0, 3.0, 4.0)
    np.testing.assert_allclose(part.axis, (0.0, 1.0), atol=1e-15)


def test_a_wall_is_one_part_per_segment(tmp_path: Path) -> None:
    sc = _load(tmp_path, WALL)
    params = ObstacleParams.from_lists([sc.obstacles])  # type: ignore[attr-defined]
    assert params.kind.shape == (1, 1, 2) and params.part_mask.all()
    np.testing.assert_allclose(params.center[0, 0], [[300.0, 40.0, 25.0], [425.0, 60.0, 25.0]])
    np.testing.assert_allclose(params.half[0, 0, :, 0], [100.0, math.hypot(50, 40) / 2])
    np.testing.assert_allclose(params.radius[0, 0], [1.0, 1.0])
    np.testing.assert_allclose(params.axis[0, 0, 1], np.array([50.0, 40.0]) / math.hypot(50, 40))


def test_padding_and_bounds_of_a_mixed_batch(tmp_path: Path) -> None:
    mixed = _load(tmp_path, CYLINDER, WALL)
    paper = load_scenario("paper")
    params = ObstacleParams.from_lists([mixed.obstacles, paper.obstacles])  # type: ignore[attr-defined]
    assert params.kind.shape == (2, len(paper.obstacles), 2)
    assert params.mask[0].tolist() == [True, True] + [False] * (len(paper.obstacles) - 2)
    assert not params.static_spheres
    assert ObstacleParams.from_lists([paper.obstacles]).static_spheres
    centers, radii = params.bounds()
    np.testing.assert_allclose(centers[1], [o.center for o in paper.obstacles])  # type: ignore[union-attr]
    np.testing.assert_allclose(radii[1], [o.radius for o in paper.obstacles])  # type: ignore[union-attr]
    assert radii[0, 0] == pytest.approx(math.hypot(4.0, 20.0))  # the cylinder's rim
    # every wall point lies within the wall's bounding sphere
    for x, y in ((200, 40), (400, 40), (450, 80)):
        for z in (0.0, 50.0):
            assert np.linalg.norm(np.array([x, y, z]) - centers[0, 1]) <= radii[0, 1] + 1e-9


def test_the_cbf_filter_refuses_shapes_it_has_no_barrier_for() -> None:
    box = {"shape": "box", "center": [300.0, 0.0, 20.0], "size": [10.0, 10.0, 10.0]}
    moving = {"center": [300.0, 0.0, 20.0], "radius": 5.0, "velocity": [0.0, 1.0, 0.0]}
    for entry, what in ((box, "a box"), (moving, "a moving sphere")):
        with pytest.raises(ScenarioError) as err:
            load_scenario("paper", {"controller.safety_filter": "cbf", "obstacles": [entry]})
        assert f"controller.safety_filter: needs every obstacle to be a sphere at rest " \
               f"(obstacles.0 is {what})" in err.value.lines[0]  # fmt: skip
    load_scenario("paper", {"controller.safety_filter": "cbf"})  # the paper's spheres: fine
