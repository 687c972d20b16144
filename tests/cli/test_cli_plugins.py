"""``uavform run --vehicle FILE.py:NAME`` and ``--world FILE.py:NAME``: the listings of
docs/extending.md flown from the command line give the numbers of the same plug-ins handed to
``simulate`` in Python, and a name that is no plug-in of its kind is refused before the run."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import uavform
from uavform.cli.main import main

DOC = Path(__file__).resolve().parents[2] / "docs" / "extending.md"


def _listing(title: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    found = [b for b in blocks if b.startswith(f"# {title}\n")]
    assert len(found) == 1, title
    return found[0]


@pytest.fixture()
def files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, dict[str, object]]:
    monkeypatch.chdir(tmp_path)
    Path("vehicle.py").write_text(_listing("saturated point mass"), encoding="utf-8")
    world = _listing("cylinder world") + "\n\n" + _listing("two pillars")
    Path("world.py").write_text(world, encoding="utf-8")
    spaces: dict[str, dict[str, object]] = {"vehicle": {}, "world": {}}
    exec(compile(Path("vehicle.py").read_text(), "vehicle.py", "exec"), spaces["vehicle"])
    exec(compile(world, "world.py", "exec"), spaces["world"])
    return spaces


def _metrics(folder: str) -> dict[str, object]:
    data = json.loads((Path(folder) / "metrics.json").read_text(encoding="utf-8"))
    return {k: v for k, v in data.items() if k not in ("provenance",)}


def test_a_vehicle_and_a_world_of_ones_own_fly_from_the_command_line(
    files: dict[str, dict[str, object]],
) -> None:
    sc = uavform.load_scenario("paper").with_overrides({"simulation.duration": 3.0})
    args = ["run", "paper", "--set", "simulation.duration=3", "--no-figures", "--no-replay"]
    assert main([*args, "--vehicle", "vehicle.py:SaturatedPointMass", "--out", "v"]) == 0
    vehicle = files["vehicle"]["SaturatedPointMass"]()  # type: ignore[operator]
    alone = uavform.simulate(sc, vehicle=vehicle).metrics()
    assert _metrics("v") == json.loads(json.dumps({k: v for k, v in alone.items()
                                                   if k != "provenance"}))  # fmt: skip
    assert main([*args, "--world", "world.py:TwoPillars", "--out", "w"]) == 0
    world = files["world"]["TwoPillars"]()  # type: ignore[operator]
    alone = uavform.simulate(sc, world=world).metrics()
    got = _metrics("w")
    assert got["min_obstacle_clearance"] == alone["min_obstacle_clearance"]
    assert np.isfinite(float(got["min_obstacle_clearance"]))  # type: ignore[arg-type]
    plain = uavform.simulate(sc).metrics()
    assert got["min_obstacle_clearance"] != plain["min_obstacle_clearance"]  # not the spheres


@pytest.mark.parametrize(
    "option, value, line",
    [
        (
            "--world",
            "world.py:CylinderWorld",
            "error: --world: CylinderWorld of world.py needs centers, radii, heights, mask",
        ),
        (
            "--vehicle",
            "world.py:TwoPillars",
            "error: --vehicle: TwoPillars of world.py must be a uavform.Vehicle subclass",
        ),
        ("--world", "nowhere.py:TwoPillars", "error: --world: nowhere.py: cannot read"),
        ("--vehicle", "vehicle.py", "error: --vehicle: 'vehicle.py': expected FILE.py:NAME"),
    ],
    ids=["needs-arguments", "wrong-kind", "no-file", "no-name"],
)
def test_a_bad_plug_in_is_refused_before_the_run(
    files: dict[str, dict[str, object]],
    capsys: pytest.CaptureFixture[str],
    option: str,
    value: str,
    line: str,
) -> None:
    assert main(["run", "paper", option, value, "--out", "x"]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith(line)
    assert not Path("x").exists()


def test_compare_flies_every_variant_with_the_users_vehicle_and_world(
    files: dict[str, dict[str, object]], capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["compare", "paper", "--variants", "paper,escape", "--vehicle",
            "vehicle.py:SaturatedPointMass", "--world", "world.py:TwoPillars",
            "--set", "simulation.duration=3", "--no-figures"]  # fmt: skip
    assert main([*args, "--out", "cmp"]) == 0
    table = json.loads(Path("cmp/comparison.json").read_text(encoding="utf-8"))
    got = {v["name"]: v["metrics"] for v in table["variants"]}
    sc = uavform.load_scenario("paper").with_overrides({"simulation.duration": 3.0})
    vehicle = files["vehicle"]["SaturatedPointMass"]()  # type: ignore[operator]
    world = files["world"]["TwoPillars"]()  # type: ignore[operator]
    alone = uavform.simulate(sc, vehicle=vehicle, world=world, backend="numpy").metrics()
    assert got["paper"]["min_obstacle_clearance"] == alone["min_obstacle_clearance"]
    assert got["paper"]["mean_control_accel"] == alone["mean_control_accel"]
    capsys.readouterr()
    # the CBF filter reads the scenario's spheres: refused when named, left out of the default
    assert main([*args[:3], "cbf", *args[4:], "--out", "cbf"]) == 2
    assert "cbf cannot run on paper: its filter reads the scenario's spheres" in (
        capsys.readouterr().err
    )
    assert main([*args, "--sweep", "none.toml", "--out", "sw"]) == 2
    assert "error: --vehicle: flies the one scenario; with --sweep" in capsys.readouterr().err
