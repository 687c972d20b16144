"""The distributions of a sweep file's ``[random]`` table, one validated model per kind.

Contract: each value of ``[random]`` is a table with exactly one kind key — ``uniform``,
``loguniform``, ``normal`` (optionally ``truncate``), ``integers`` or ``choice`` — and
:meth:`draw` takes one value from an explicit :class:`numpy.random.Generator`. Ranges are
inclusive ``[min, max]``; the unit is that of the scenario field the value goes to.
"""

from __future__ import annotations

import copy
import math
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator

__all__ = [
    "KINDS",
    "Choice",
    "Distribution",
    "Integers",
    "LogUniform",
    "Normal",
    "Uniform",
]

_CONFIG = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)

#: Redraws of a truncated normal before giving up (the interval holds too little mass).
MAX_TRIES = 10_000


def _tuples(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _ordered(pair: tuple[float, float]) -> tuple[float, float]:
    if pair[0] > pair[1]:
        raise ValueError(f"must be [min, max] with min <= max (got {list(pair)})")
    return pair


class _Kind(BaseModel):
    model_config = _CONFIG

    def draw(self, rng: np.random.Generator) -> Any:
        """One value drawn from ``rng``."""
        raise NotImplementedError


class Uniform(_Kind):
    """``{ uniform = [min, max] }``: a float, uniform on ``[min, max]``."""

    uniform: tuple[float, float]

    _pair = field_validator("uniform", mode="before")(_tuples)

    @field_validator("uniform")
    @classmethod
    def _check(cls, pair: tuple[float, float]) -> tuple[float, float]:
        return _ordered(pair)

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(*self.uniform))


class LogUniform(_Kind):
    """``{ loguniform = [min, max] }``, 0 < min: a float whose logarithm is uniform."""

    loguniform: tuple[float, float]

    _pair = field_validator("loguniform", mode="before")(_tuples)

    @field_validator("loguniform")
    @classmethod
    def _check(cls, pair: tuple[float, float]) -> tuple[float, float]:
        if pair[0] <= 0:
            raise ValueError(f"must be [min, max] with min > 0 (got {list(pair)})")
        return _ordered(pair)

    def draw(self, rng: np.random.Generator) -> float:
        lo, hi = self.loguniform
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


class Normal(_Kind):
    """``{ normal = [mean, std], truncate = [min, max] }``: a float; with ``truncate``,
    draws outside ``[min, max]`` are drawn again (a truncated normal)."""

    normal: tuple[float, float]
    truncate: tuple[float, float] | None = None

    _pair = field_validator("normal", "truncate", mode="before")(_tuples)

    @field_validator("normal")
    @classmethod
    def _check(cls, pair: tuple[float, float]) -> tuple[float, float]:
        if pair[1] < 0:
            raise ValueError(f"must be [mean, std] with std >= 0 (got {list(pair)})")
        return pair

    @field_validator("truncate")
    @classmethod
    def _check_truncate(cls, pair: tuple[float, float] | None) -> tuple[float, float] | None:
        return None if pair is None else _ordered(pair)

    def draw(self, rng: np.random.Generator) -> float:
        mean, std = self.normal
        if self.truncate is None:
            return float(rng.normal(mean, std))
        lo, hi = self.truncate
        for _ in range(MAX_TRIES):
            x = float(rng.normal(mean, std))
            if lo <= x <= hi:
                return x
        raise ValueError(
            f"truncate = {[lo, hi]} keeps almost none of normal = {[mean, std]} "
            f"(no draw inside in {MAX_TRIES} tries)"
        )


class Integers(_Kind):
    """``{ integers = [min, max] }``: an integer, uniform on ``min … max`` inclusive."""

    integers: tuple[int, int]

    _pair = field_validator("integers", mode="before")(_tuples)

    @field_validator("integers")
    @classmethod
    def _check(cls, pair: tuple[int, int]) -> tuple[int, int]:
        return _ordered(pair)  # type: ignore[return-value]

    def draw(self, rng: np.random.Generator) -> int:
        lo, hi = self.integers
        return int(rng.integers(lo, hi + 1))


class Choice(_Kind):
    """``{ choice = [a, b, …] }``: one of the listed TOML values, each equally likely."""

    choice: list[Any] = Field(min_length=1)

    def draw(self, rng: np.random.Generator) -> Any:
        return copy.deepcopy(self.choice[int(rng.integers(len(self.choice)))])


#: Kind key → model, in the order the error message lists them.
KINDS: dict[str, type[_Kind]] = {
    "uniform": Uniform,
    "loguniform": LogUniform,
    "normal": Normal,
    "integers": Integers,
    "choice": Choice,
}


def _kind(value: Any) -> str | None:
    if isinstance(value, dict):
        found = [k for k in KINDS if k in value]
        return found[0] if len(found) == 1 else None
    if isinstance(value, _Kind):
        return next(k for k, model in KINDS.items() if isinstance(value, model))
    return None


#: One value of ``[random]``: a table naming exactly one distribution kind.
Distribution = Annotated[
    Annotated[Uniform, Tag("uniform")]
    | Annotated[LogUniform, Tag("loguniform")]
    | Annotated[Normal, Tag("normal")]
    | Annotated[Integers, Tag("integers")]
    | Annotated[Choice, Tag("choice")],
    Discriminator(
        _kind,
        custom_error_type="distribution",
        custom_error_message="must be a table with exactly one of "
        + ", ".join(KINDS)
        + ", e.g. { uniform = [20.0, 30.0] }",
    ),
]
