"""A tiny suite definition for the suite's tests: the built-in traffic and clutter families
shrunk to two levels each, two to four draws per level, a short clutter flight."""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from uavform.suite.definition import definition_folder

TINY_SUITE = """\
name = "tiny"
release = 1
families = ["traffic", "clutter"]

[tiers]
smoke = 2
standard = 3
full = 4

[criteria]
chatter_max = 2
deadlock_window = 2.0
deadlock_fraction = 0.1
"""

TRAFFIC_LEVELS = """
[[levels]]
difficulty = { speed = 5.0, crossings = 1 }
sweep = { obstacles = { count = [1, 1], speed = [5.0, 5.0] } }
[[levels]]
difficulty = { speed = 30.0, crossings = 2 }
sweep = { obstacles = { count = [2, 2], speed = [30.0, 30.0] } }
"""

# a sphere level (the cbf variant flies it) and a pole level (it cannot)
CLUTTER_LEVELS = """
[[levels]]
difficulty = { density = 4.0, shape = "sphere" }
sweep = { obstacles = { count = [4, 4], radius = [3.0, 8.0] } }
[[levels]]
difficulty = { density = 4.0, shape = "cylinder" }
[levels.sweep.obstacles]
count = [4, 4]
shape = "cylinder"
radius = [1.5, 3.0]
height = [40.0, 60.0]
"""


def _shrink(text: str, levels: str, subs: dict[str, str]) -> str:
    """A built-in family file with its levels replaced by ``levels``, its search on level 0
    and each pattern of ``subs`` (one line each) replaced."""
    head, rest = text.split("[[levels]]", 1)
    search = re.sub(r"^level = \d+", "level = 0", rest[rest.index("[search]") :], flags=re.M)
    for pattern, new in subs.items():
        head, n = re.subn(pattern, new, head, flags=re.M)
        assert n == 1, pattern
    return head + levels + "\n" + search


def make_tiny(folder: Path) -> Path:
    """Write the tiny definition into ``folder`` (created); returns it."""
    src = definition_folder()
    (folder / "families").mkdir(parents=True)
    (folder / "suite.toml").write_text(TINY_SUITE, encoding="utf-8")
    traffic = (src / "families" / "traffic.toml").read_text(encoding="utf-8")
    (folder / "families" / "traffic.toml").write_text(
        _shrink(traffic, TRAFFIC_LEVELS, {}), encoding="utf-8"
    )
    clutter = (src / "families" / "clutter.toml").read_text(encoding="utf-8")
    short = {
        r'^"simulation\.duration" = .*$': '"simulation.duration" = 10.0',
        r"^goal = .*$": "goal = 200.0",
        r"^region = .*$": "region = [[60.0, -60.0], [160.0, 60.0]]",
    }
    (folder / "families" / "clutter.toml").write_text(
        _shrink(clutter, CLUTTER_LEVELS, short), encoding="utf-8"
    )
    return folder


@pytest.fixture(scope="session")
def tiny_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny definition's folder (do not edit it: copy it)."""
    return make_tiny(tmp_path_factory.mktemp("tiny") / "definition")


@pytest.fixture
def copy_builtin(tmp_path: Path) -> Callable[[], Path]:
    """Copies of the built-in definition folder under ``tmp_path``."""
    count = 0

    def copy() -> Path:
        nonlocal count
        count += 1
        return Path(shutil.copytree(definition_folder(), tmp_path / f"definition-{count}"))

    return copy
