"""The suite's definition: its families, their levels and seed banks, the tiers and the
criteria, read from the versioned files in ``uavform/suite/definitions/`` (docs/suite.md).

Contract: :func:`load_definition` reads ``suite.toml`` and every family file it lists,
validates them (strict, unknown keys refused) and returns a :class:`Definition` whose
``version`` is the file's ``release`` followed by a hash of every file's text, so that any
change to a family, a level, a seed or a criterion gives another version. A family's level is
a sweep file (docs/sweeps.md) made of the family's ``[sweep]`` table with the level's own
``sweep`` table merged into it; :meth:`Family.level_sweep` gives it. Nothing here runs a
simulation.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from uavform.config.scenario import ScenarioError

__all__ = [
    "TIERS",
    "Definition",
    "Family",
    "Level",
    "SearchSpace",
    "definition_folder",
    "load_definition",
    "merged",
]

#: The tiers, smallest first.
TIERS = ("smoke", "standard", "full")

_CONFIG = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)

#: A difficulty value: a number on the family's axis, or a name of its series.
Value = float | int | str


class Level(BaseModel):
    """One level of a family: where it stands on the difficulty axis (``difficulty``: the
    family's ``axis`` and ``series`` keys, and any other fact worth showing) and what it
    changes in the family's sweep (``sweep``, merged into it)."""

    model_config = _CONFIG

    difficulty: dict[str, Value]
    sweep: dict[str, Any] = Field(default_factory=dict)


class SearchSpace(BaseModel):
    """The worst-case search of a family: the level whose sweep it changes and its
    parameters, dotted key → ``[low, high]``. A key of the sweep's ``[obstacles]`` or
    ``[route]`` table (``obstacles.width``) sets that range to one value; any other key is a
    scenario key set for the run (``leader.speed_ref``)."""

    model_config = _CONFIG

    level: int = Field(0, ge=0)
    parameters: dict[str, tuple[float, float]] = Field(min_length=2)

    @model_validator(mode="before")
    @classmethod
    def _lists_to_tuples(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("parameters"), dict):
            params = {
                k: tuple(v) if isinstance(v, list) else v for k, v in data["parameters"].items()
            }
            return {**data, "parameters": params}
        return data

    @model_validator(mode="after")
    def _ranges(self) -> SearchSpace:
        for key, (lo, hi) in self.parameters.items():
            if not lo < hi:
                raise ValueError(f"parameters.{key}: must be [low, high] with low < high")
        return self


class Family(BaseModel):
    """A task family: what it tests (``title``, ``why``), its difficulty ``axis`` (a key of
    every level's ``difficulty``) and optional ``series`` (one curve per value), the
    ``goal`` m along the route every UAV must pass, the ``seed`` of its bank of draws, the
    ``sweep`` table shared by its levels, the ``levels`` and the worst-case ``search``."""

    model_config = _CONFIG

    name: str = Field(pattern=r"^[a-z0-9-]+$")
    title: str
    why: str
    axis: str
    axis_label: str
    series: str | None = None
    series_label: str = ""
    goal: float = Field(gt=0, description="m along the route")
    seed: int = Field(ge=0)
    sweep: dict[str, Any]
    levels: list[Level] = Field(min_length=1)
    search: SearchSpace | None = None

    @model_validator(mode="after")
    def _levels_on_the_axis(self) -> Family:
        for i, level in enumerate(self.levels):
            for key in (self.axis, *([self.series] if self.series else [])):
                if key not in level.difficulty:
                    raise ValueError(f"levels.{i}.difficulty: has no {key!r} (the family's axis)")
            if not isinstance(level.difficulty[self.axis], int | float):
                raise ValueError(f"levels.{i}.difficulty.{self.axis}: must be a number")
        if self.search is not None and self.search.level >= len(self.levels):
            raise ValueError(f"search.level: must be < {len(self.levels)} (the levels)")
        return self

    def level_sweep(self, level: int, samples: int) -> dict[str, Any]:
        """The sweep file's table of level ``level`` with ``samples`` draws from the family's
        seed bank (every level draws from the same bank)."""
        body = merged(self.sweep, self.levels[level].sweep)
        return {**body, "name": f"{self.name}-{level}", "samples": samples, "seed": self.seed}

    def label(self, level: int) -> str:
        """A short label of a level: its axis value, and its series value when there is one."""
        d = self.levels[level].difficulty
        text = f"{self.axis} = {d[self.axis]:g}"
        return text if self.series is None else f"{text}, {self.series} = {d[self.series]}"


class _Criteria(BaseModel):
    model_config = _CONFIG

    chatter_max: int = Field(ge=0)
    deadlock_window: float = Field(gt=0, description="s")
    deadlock_fraction: float = Field(gt=0, lt=1)


class _Tiers(BaseModel):
    model_config = _CONFIG

    smoke: int = Field(ge=1)
    standard: int = Field(ge=1)
    full: int = Field(ge=1)

    @model_validator(mode="after")
    def _growing(self) -> _Tiers:
        if not self.smoke <= self.standard <= self.full:
            raise ValueError("must grow: smoke <= standard <= full")
        return self


class _SuiteFile(BaseModel):
    model_config = _CONFIG

    name: str
    release: int = Field(ge=1)
    families: list[str] = Field(min_length=1)
    tiers: _Tiers
    criteria: _Criteria


@dataclass(frozen=True)
class Definition:
    """The validated suite: ``name``, ``version`` (``release`` + hash), ``families`` by name
    in order, samples per level of each tier (``tiers``), the criteria's limits
    (``chatter_max``, ``deadlock_window`` s, ``deadlock_fraction``) and every file's text
    (``texts``, file name → text) for the record."""

    name: str
    version: str
    families: dict[str, Family]
    tiers: dict[str, int]
    chatter_max: int
    deadlock_window: float
    deadlock_fraction: float
    texts: dict[str, str]

    def samples(self, tier: str) -> int:
        """Draws per level of ``tier``; raises ``ValueError`` naming the tiers."""
        if tier not in self.tiers:
            raise ValueError(f"unknown tier {tier!r} (one of {', '.join(TIERS)})")
        return self.tiers[tier]

    def runs(self, tier: str) -> int:
        """Runs of one entrant in ``tier`` (every level of every family)."""
        return self.samples(tier) * sum(len(f.levels) for f in self.families.values())


def merged(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` merged into it, tables recursively (other values replaced)."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def definition_folder() -> Path:
    """The folder of the built-in definition files."""
    return Path(str(resources.files("uavform.suite") / "definitions"))


def _problems(source: str, exc: ValidationError) -> list[str]:
    return [
        f"error: {source}: {'.'.join(str(p) for p in e['loc']) or '<top level>'}: {e['msg']}"
        for e in exc.errors()
    ]


def _read(path: Path) -> tuple[dict[str, Any], str]:
    try:
        text = path.read_text(encoding="utf-8")
        return tomllib.loads(text), text
    except FileNotFoundError:
        raise ScenarioError([f"error: {path}: no such suite file"]) from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError([f"error: {path}: cannot read: {exc}"]) from None


def load_definition(folder: str | Path | None = None) -> Definition:
    """The suite defined by ``folder/suite.toml`` and ``folder/families/NAME.toml``
    (``None``: the built-in one). Raises :class:`~uavform.config.scenario.ScenarioError`
    with one ``error: FILE: FIELD: RULE`` line per problem."""
    root = Path(folder) if folder is not None else definition_folder()
    data, text = _read(root / "suite.toml")
    try:
        suite = _SuiteFile.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_problems(str(root / "suite.toml"), exc)) from None
    texts, families, lines = {"suite.toml": text}, {}, []
    for name in suite.families:
        path = root / "families" / f"{name}.toml"
        fdata, ftext = _read(path)
        texts[f"families/{name}.toml"] = ftext
        try:
            family = Family.model_validate(fdata)
        except ValidationError as exc:
            lines += _problems(str(path), exc)
            continue
        if family.name != name:
            lines.append(f"error: {path}: name: must be {name!r} (the file's name)")
        families[name] = family
    if lines:
        raise ScenarioError(lines)
    digest = hashlib.sha256()
    for key in sorted(texts):
        digest.update(key.encode() + b"\0" + texts[key].encode() + b"\0")
    c = suite.criteria
    return Definition(
        name=suite.name,
        version=f"{suite.release}+{digest.hexdigest()[:10]}",
        families=families,
        tiers=suite.tiers.model_dump(),
        chatter_max=c.chatter_max,
        deadlock_window=c.deadlock_window,
        deadlock_fraction=c.deadlock_fraction,
        texts=texts,
    )
