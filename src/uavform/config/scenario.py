"""The validated scenario model: sections, TOML load/dump and ``--set`` overrides.

Contract: a :class:`Scenario` is frozen and fully validated; every field has a unit and the
paper's default (docs/scenario.md), so a file names only what it changes. Anything wrong with the
input
is reported as :class:`ScenarioError`, whose ``lines`` read
``error: FILE: FIELD: RULE (got VALUE)``; nothing else in the library re-checks the values.
"""

from __future__ import annotations

import contextlib
import math
import re
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import tomli_w
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from uavform.config.controller_options import ControllerOptions
from uavform.config.disturbance_options import Disturbances, disturbance_problems
from uavform.config.memory import SCENARIO_BYTES_PER_UAV, available_memory, human_bytes
from uavform.model.formation import block_offsets, v_offsets

__all__ = [
    "Control",
    "ControllerOptions",
    "Detection",
    "Formation",
    "Leader",
    "Obstacle",
    "Reference",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "builtin_scenarios",
    "dump_scenario",
    "load_scenario",
    "parse_override",
]

Vec3 = Annotated[tuple[float, float, float], Field(description="3-vector, m")]

_CONFIG = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)

#: Heading norms this close to 1 are taken as already unit, so that dump → load is exact.
_UNIT_TOL = 1e-12


class _Section(BaseModel):
    model_config = _CONFIG

    @field_validator("*", mode="before")
    @classmethod
    def _lists_to_tuples(cls, value: Any) -> Any:
        # TOML arrays arrive as lists; strict mode only takes tuples for fixed-length fields.
        return _to_tuples(value)


def _to_tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_to_tuples(v) for v in value)
    return value


class Simulation(_Section):
    """Time base: ``duration`` (s), sample time ``dt`` (s), ``seed`` for anything random."""

    duration: float = Field(32.0, gt=0, description="simulated time, s")
    dt: float = Field(0.01, gt=0, description="sample time Δt, s")
    seed: int = Field(0, ge=0, description="seed of every random draw")


class Leader(_Section):
    """The virtual leader: start point, heading ``d_f`` and adaptive speed law (eq. 3)."""

    start: Vec3 = Field((0.0, 0.0, 20.0), description="p_l(0), m")
    heading: Vec3 = Field((1.0, 0.0, 0.0), description="d_f, unit, horizontal")
    speed_ref: float = Field(25.0, gt=0, description="v_ref, m/s")
    lambda_s: float = Field(1.0, ge=0, description="λ_s, sensitivity, 1")
    error_threshold: float = Field(2.0, ge=0, description="E_th, m")
    error_scale: float = Field(10.0, gt=0, description="L, m")

    @field_validator("heading")
    @classmethod
    def _unit_horizontal(cls, h: tuple[float, float, float]) -> tuple[float, float, float]:
        norm = math.hypot(*h)
        if norm == 0.0:
            raise ValueError("must be a non-zero vector")
        if abs(h[2]) > 1e-9 * norm:
            raise ValueError("must be horizontal (z component 0)")
        if abs(norm - 1.0) <= _UNIT_TOL and h[2] == 0.0:
            return h
        return (h[0] / norm, h[1] / norm, 0.0)


class Formation(_Section):
    """Formation offsets in the leader frame ``(forward, left, up)``, m, and smoothing λ_f.

    ``v_shape`` (O_V) and ``single_file`` (O_L) may be given explicitly, one offset per UAV;
    when left out they are generated for ``count`` UAVs: O_V as a V (``pattern = "v"``, the
    paper's with the default spacing) or a block of ``columns`` (``pattern = "block"``), and
    O_L as ``file_columns`` files ``file_spacing`` apart (1: a single file). Generated offsets
    are not written to the resolved file, so changing ``count`` regenerates them.
    """

    count: int = Field(5, ge=1, description="N, number of follower UAVs")
    pattern: Literal["v", "block"] = Field("v", description="generator of O_V when not given")
    spacing: tuple[float, float] = Field(
        (15.0, 15.0), description="(back, aside) between ranks / rows and columns, m"
    )
    columns: int | None = Field(None, ge=1, description="block columns (default ⌈√N⌉)")
    file_spacing: float = Field(15.0, gt=0, description="along-route spacing in O_L, m")
    file_columns: int = Field(1, ge=1, description="columns of O_L (1: single file)")
    # None only until validation has generated them: every validated Formation has both
    v_shape: tuple[Vec3, ...] = Field(None, description="O_V, m, leader frame")  # type: ignore[arg-type]
    single_file: tuple[Vec3, ...] = Field(None, description="O_L, m, leader frame")  # type: ignore[arg-type]
    smoothing: float = Field(0.1, gt=0, le=1, description="λ_f, in (0, 1]")
    _generated: frozenset[str] = PrivateAttr(default=frozenset())

    @field_validator("count")
    @classmethod
    def _fits_in_memory(cls, count: int) -> int:
        # the offsets are generated as Python tuples: a count far beyond the machine's memory
        # would take it all before any check of the run could refuse it
        need = count * SCENARIO_BYTES_PER_UAV
        if need > 1 << 28:
            available = available_memory()
            if available is not None and need > available:
                raise ValueError(
                    f"a formation of {count} UAVs needs about {human_bytes(need)} of memory "
                    f"just to be set up (this machine has {human_bytes(available)} "
                    "available); fly fewer UAVs"
                )
        return count

    @field_validator("spacing")
    @classmethod
    def _positive(cls, spacing: tuple[float, float]) -> tuple[float, float]:
        if min(spacing) <= 0:
            raise ValueError(f"must be > 0 (got {list(spacing)})")
        return spacing

    @field_validator("v_shape", "single_file", mode="after")
    @classmethod
    def _floats(cls, offsets: tuple[Vec3, ...]) -> tuple[Vec3, ...]:
        if offsets is None:
            return None
        return tuple((float(a), float(b), float(c)) for a, b, c in offsets)

    @model_validator(mode="after")
    def _generate(self) -> Formation:
        back, aside = self.spacing
        generated: set[str] = set()
        if self.v_shape is None:
            if self.pattern == "v":
                v = v_offsets(self.count, back, aside)
            else:
                cols = self.columns or math.ceil(math.sqrt(self.count))
                v = block_offsets(self.count, cols, back, aside)
            object.__setattr__(self, "v_shape", tuple(v))
            generated.add("v_shape")
        if self.single_file is None:
            f = block_offsets(self.count, self.file_columns, self.file_spacing, aside)
            object.__setattr__(self, "single_file", tuple(f))
            generated.add("single_file")
        self._generated = frozenset(generated)
        return self

    @property
    def generated(self) -> frozenset[str]:
        """Which of ``v_shape``, ``single_file`` were generated rather than given."""
        return self._generated


class Detection(_Section):
    """Restricted-space recognition window (eqs. 4–5)."""

    range: float = Field(75.0, gt=0, description="R_det, m ahead of the leader")
    lateral: float = Field(40.0, ge=0, description="W_det, m from the route to the surface")


class Control(_Section):
    """Gains and distances of the command (eqs. 8–14)."""

    kp: float = Field(5.0, gt=0, description="K_p, 1/s²")
    kv: float = Field(6.0, ge=0, description="K_v, 1/s")
    k_obs: float = Field(2000.0, ge=0, description="K_obs, m⁴/s²")
    d_obs: float = Field(25.0, gt=0, description="d_obs, influence distance, m")
    d_min: float = Field(0.5, gt=0, description="d_min, regularisation distance, m")
    k_col: float = Field(350.0, ge=0, description="K_col, m⁴/s²")
    d_col: float = Field(8.0, gt=0, description="d_col, activation distance, m")
    speed_min: float = Field(10.0, ge=0, description="v_min, m/s")
    speed_max: float = Field(40.0, gt=0, description="v_max, m/s")


class Obstacle(_Section):
    """A sphere: ``center`` (m) and ``radius`` (m)."""

    center: Vec3 = Field(description="c_j, m")
    radius: float = Field(gt=0, description="ρ_j, m")


class Reference(_Section):
    """Published values a run is compared with in ``report.md`` (all optional).

    Keys are metric names of ``metrics.json``; ``single_file_windows`` is a list of
    ``[t_on, t_off]`` in s. ``source`` names where the numbers come from.
    """

    source: str = "reference"
    mean_control_accel: float | None = None
    speed_min: float | None = None
    speed_max: float | None = None
    initial_min_separation: float | None = None
    min_obstacle_clearance: float | None = None
    min_separation: float | None = None
    v_shape_fraction: float | None = None
    single_file_fraction: float | None = None
    single_file_windows: tuple[tuple[float, float], ...] | None = None


#: A cross-field problem: the field to name, the rule broken, and every field the rule reads.
_Problem = tuple[str, str, tuple[str, ...]]


class _CrossFieldError(ValueError):
    """Raised by :meth:`Scenario._cross_checks` with every problem it found."""

    def __init__(self, problems: list[_Problem]):
        super().__init__("; ".join(f"{f}: {r}" for f, r, _ in problems))
        self.problems = problems


def _cross_field_problems(
    sim: Simulation | None,
    lead: Leader | None,
    form: Formation | None,
    ctl: Control | None,
    obstacles: list[tuple[int, Obstacle]],
) -> list[_Problem]:
    """Rules between fields; a rule whose sections are missing (invalid) is skipped."""
    problems: list[_Problem] = []

    def check(ok: bool, field: str, rule: str, got: object, *others: str) -> None:
        if not ok:
            problems.append((field, f"{rule} (got {got})", (field, *others)))

    if sim is not None:
        check(sim.dt <= sim.duration, "simulation.dt",
              f"must be <= simulation.duration ({sim.duration:g})", sim.dt,
              "simulation.duration")  # fmt: skip
    if ctl is not None:
        for other in ("d_obs", "d_col"):
            check(ctl.d_min < getattr(ctl, other), "control.d_min",
                  f"must be < control.{other} ({getattr(ctl, other):g}), or repulsion attracts",
                  ctl.d_min, f"control.{other}")  # fmt: skip
    if ctl is not None and lead is not None:
        check(ctl.speed_min <= lead.speed_ref, "control.speed_min",
              f"must be <= leader.speed_ref ({lead.speed_ref:g})", ctl.speed_min,
              "leader.speed_ref")  # fmt: skip
        check(lead.speed_ref <= ctl.speed_max, "leader.speed_ref",
              f"must be <= control.speed_max ({ctl.speed_max:g})", lead.speed_ref,
              "control.speed_max")  # fmt: skip
    if form is None:
        return problems
    for key in ("v_shape", "single_file"):
        offsets = getattr(form, key)
        check(len(offsets) == form.count, f"formation.{key}",
              f"must have formation.count = {form.count} offsets", len(offsets),
              "formation.count")  # fmt: skip
        first: dict[tuple[float, float, float], int] = {}
        for i, o in enumerate(offsets):
            j = first.setdefault(o, i)
            check(j == i, f"formation.{key}", f"offsets {j} and {i} must differ", list(o))
    if lead is not None and obstacles and len(form.v_shape) == form.count:
        starts = np.asarray(_start_positions(lead, form))
        for j, ob in obstacles:
            surface = np.linalg.norm(starts - np.asarray(ob.center), axis=1) - ob.radius
            for i in np.flatnonzero(surface <= 0.0)[:3]:  # a few suffice to locate the clash
                check(False, f"obstacles.{j}", f"UAV {i} must not start inside",
                      f"surface distance {surface[i]:.3g} m", "leader.start", "leader.heading",
                      "formation.v_shape")  # fmt: skip
    return problems


def _start_positions(lead: Leader, form: Formation) -> list[tuple[float, float, float]]:
    fx, fy, _ = lead.heading
    sx, sy, sz = lead.start
    return [(sx + a * fx - b * fy, sy + a * fy + b * fx, sz + c) for a, b, c in form.v_shape]


class Scenario(_Section):
    """One complete, validated scenario (docs/scenario.md). Frozen: derive variants with
    ``model_copy``."""

    name: str = Field("scenario", pattern=r"^[a-z0-9-]+$")
    description: str = ""
    simulation: Simulation = Simulation()
    leader: Leader = Leader()
    formation: Formation = Formation()
    detection: Detection = Detection()
    control: Control = Control()
    obstacles: tuple[Obstacle, ...] = ()
    reference: Reference | None = None
    controller: ControllerOptions = ControllerOptions()  # variants beyond the paper, all off
    disturbances: Disturbances | None = None  # absent = the model of docs/model.md exactly

    @model_validator(mode="after")
    def _cross_checks(self) -> Scenario:
        problems = _cross_field_problems(
            self.simulation, self.leader, self.formation, self.control,
            list(enumerate(self.obstacles)),
        )  # fmt: skip
        problems += disturbance_problems(
            self.disturbances, self.formation.count, self.simulation.duration
        )
        if problems:
            raise _CrossFieldError(problems)
        return self

    # -- convenience -------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        """``K = round(duration / dt)``: the index of the last sample."""
        return round(self.simulation.duration / self.simulation.dt)

    def leader_frame(self) -> tuple[tuple[float, float, float], ...]:
        """``(d_f, d_r, d_u)``: forward, left and up unit vectors of the leader frame."""
        fx, fy, _ = self.leader.heading
        return (fx, fy, 0.0), (-fy, fx, 0.0), (0.0, 0.0, 1.0)

    def start_positions(self) -> list[tuple[float, float, float]]:
        """``p_i(0) = p_l(0) + o_i^V`` in the world frame, m, one per UAV."""
        return _start_positions(self.leader, self.formation)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain TOML-ready data (every default written out)."""
        data: dict[str, Any] = _to_lists(self.model_dump(mode="python", exclude_none=True))
        for key in self.formation.generated:  # regenerated on load, so count can change
            del data["formation"][key]
        if self.controller == ControllerOptions():
            # all off: left out, so that a plain scenario's resolved file (and a sweep's run
            # ids, hashes of it) stay what they were before the section existed
            del data["controller"]
        return data

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new scenario with dotted-key ``overrides`` applied and the whole validated again."""
        return _validate(apply_overrides(self.to_dict(), overrides), "<scenario>", set(overrides))


def _to_lists(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_to_lists(v) for v in value]
    if isinstance(value, dict):
        return {k: _to_lists(v) for k, v in value.items()}
    return value


class ScenarioError(ValueError):
    """Bad scenario input. ``lines`` holds one ``error: FILE: FIELD: RULE`` line per problem."""

    def __init__(self, lines: list[str]):
        super().__init__("\n".join(lines))
        self.lines = lines


# -- error messages -----------------------------------------------------------------------------
_RULES = {
    "greater_than": "must be > {gt}",
    "greater_than_equal": "must be >= {ge}",
    "less_than": "must be < {lt}",
    "less_than_equal": "must be <= {le}",
    "finite_number": "must be a finite number",
    "float_type": "must be a number",
    "int_type": "must be an integer",
    "string_type": "must be a string",
    "bool_type": "must be true or false",
    "extra_forbidden": "unknown key",
    "missing": "is required",
    "string_pattern_mismatch": "must match {pattern}",
    "model_type": "must be a table",
    "dict_type": "must be a table",
    "tuple_type": "must be an array",
    "list_type": "must be an array",
}


def _field_name(loc: tuple[int | str, ...]) -> str:
    return ".".join(str(p) for p in loc) or "<top level>"


def _format_errors(exc: ValidationError, source: str, from_overrides: set[str]) -> list[str]:
    lines = []
    for err in exc.errors():
        ctx = err.get("ctx") or {}
        inner = ctx.get("error")
        if isinstance(inner, _CrossFieldError):
            problems = inner.problems
        else:
            loc = tuple(p for p in err["loc"] if not str(p).startswith("function-"))
            kind = err["type"]
            if kind == "missing" and loc and isinstance(loc[-1], int):
                loc, kind = loc[:-1], "too_short"  # a short fixed-length array
                ctx = {"min_length": int(err["loc"][-1]) + 1, "actual_length": len(err["input"])}
            if kind in ("too_short", "too_long"):
                rule = f"must have {_expected_length(ctx)} items (got {ctx.get('actual_length')})"
            elif kind == "value_error":
                rule = str(inner) if inner is not None else err["msg"]
            else:
                rule = _RULES.get(kind, err["msg"]).format(
                    **{k: f"{v:g}" if isinstance(v, float) else v for k, v in ctx.items()}
                )
            if kind not in ("missing", "too_short", "too_long") and "input" in err:
                rule += f" (got {_show(err['input'])})"
            problems = [(_field_name(loc), rule, (_field_name(loc),))]
        lines.extend(_problem_lines(problems, source, from_overrides))
    return lines


def _problem_lines(problems: list[_Problem], source: str, from_overrides: set[str]) -> list[str]:
    """``error: SOURCE: FIELD: RULE`` lines; SOURCE is ``--set`` when an override is involved."""
    lines = []
    for field, rule, involved in problems:
        overridden = any(_overridden(f, from_overrides) for f in involved)
        lines.append(f"error: {'--set' if overridden else source}: {field}: {rule}")
    return lines


def _valid_sections(data: Any, failed: set[str]) -> tuple[list[Any], list[tuple[int, Obstacle]]]:
    """Sections of raw ``data`` with the ``failed`` fields left at their defaults, validated
    one by one (``None`` where a section still fails), and the obstacles that validate."""
    sections: list[Any] = []
    for key, model in (
        ("simulation", Simulation), ("leader", Leader), ("formation", Formation),
        ("control", Control),
    ):  # fmt: skip
        raw = data.get(key, {})
        if isinstance(raw, dict):
            raw = {k: v for k, v in raw.items() if f"{key}.{k}" not in failed}
        try:
            sections.append(model.model_validate(raw))
        except ValidationError:
            sections.append(None)
    obstacles = []
    raw_obstacles = data.get("obstacles", [])
    for j, item in enumerate(raw_obstacles if isinstance(raw_obstacles, list) else []):
        with contextlib.suppress(ValidationError):
            obstacles.append((j, Obstacle.model_validate(item)))
    return sections, obstacles


def _expected_length(ctx: Mapping[str, Any]) -> str:
    lo, hi = ctx.get("min_length"), ctx.get("max_length")
    return str(lo if lo is not None else hi)


def _show(value: Any) -> str:
    if isinstance(value, dict):
        return "a table"
    text = repr(list(value) if isinstance(value, tuple) else value)
    return text if len(text) <= 60 else text[:57] + "..."


def _overridden(field: str, keys: set[str]) -> bool:
    return any(field == k or field.startswith(k + ".") or k.startswith(field + ".") for k in keys)


# -- overrides ----------------------------------------------------------------------------------
def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``SECTION.KEY=VALUE`` (VALUE in TOML syntax; a bare word is a string).

    Returns ``(dotted_key, value)``. Raises :class:`ScenarioError` when there is no ``=``.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError([f"error: --set: {text!r}: must look like SECTION.KEY=VALUE"])
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def apply_overrides(data: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Set dotted keys (``"control.kp"``, ``"obstacles.0.radius"``) in a copy of raw ``data``.

    Missing tables are created, so an unknown section is reported by validation, not here.
    """
    out: dict[str, Any] = _deep_copy(data)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        node: Any = out
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            if isinstance(node, list):
                idx = int(part) if part.isdigit() else -1
                if not 0 <= idx < len(node):
                    raise ScenarioError(
                        [f"error: --set: {dotted}: index {part} out of range (0..{len(node) - 1})"]
                    )
                if last:
                    node[idx] = value
                else:
                    node = node[idx]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    node = node.setdefault(part, {})
            else:
                raise ScenarioError(
                    [f"error: --set: {dotted}: {'.'.join(parts[:i])} is not a table"]
                )
    return out


def _deep_copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value


# -- load / dump --------------------------------------------------------------------------------
def builtin_scenarios() -> dict[str, str]:
    """Names of the built-in scenarios mapped to their one-line descriptions."""
    out = {}
    for entry in sorted(resources.files("uavform.scenarios").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text(encoding="utf-8"))
            out[entry.name.removesuffix(".toml")] = str(data.get("description", ""))
    return out


def _read(name_or_path: str | Path) -> tuple[dict[str, Any], str]:
    """Raw TOML data and the source name used in error lines."""
    source = str(name_or_path)
    path = Path(source)
    builtin = resources.files("uavform.scenarios").joinpath(f"{source}.toml")
    is_builtin = not path.suffix and "/" not in source and builtin.is_file()
    if is_builtin:
        text = builtin.read_text(encoding="utf-8")
    elif path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError([f"error: {source}: cannot read: {exc}"]) from None
    else:
        known = ", ".join(builtin_scenarios())
        raise ScenarioError(
            [f"error: {source}: no such file or built-in scenario (built-in: {known})"]
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"error: {source}: not valid TOML: {exc}"]) from None
    if not is_builtin:
        # a hand-written file without a name is named after the file, so runs/<name> is useful
        stem = re.sub(r"[^a-z0-9-]+", "-", path.stem.lower()).strip("-")
        data.setdefault("name", stem or "scenario")
    return data, source


def _validate(data: dict[str, Any], source: str, from_overrides: set[str]) -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        lines = _format_errors(exc, source, from_overrides)
        if not any(isinstance((e.get("ctx") or {}).get("error"), _CrossFieldError)
                   for e in exc.errors()):  # fmt: skip
            # the model-level rules did not run: check those that read only valid fields
            failed = {".".join(str(p) for p in e["loc"][:2]) for e in exc.errors()}
            (sim, lead, form, ctl), obstacles = _valid_sections(data, failed)
            problems = [
                pr
                for pr in _cross_field_problems(sim, lead, form, ctl, obstacles)
                if not any(_overridden(f, failed) for f in pr[2])
            ]
            lines.extend(_problem_lines(problems, source, from_overrides))
        raise ScenarioError(lines) from None


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name, or a TOML file by path, and validate it.

    ``overrides`` maps dotted keys (``"control.kp"``) to values, applied before validation
    exactly like ``--set`` on the command line. Raises :class:`ScenarioError` on bad input.
    """
    data, source = _read(name_or_path)
    overrides = dict(overrides or {})
    return _validate(apply_overrides(data, overrides), source, set(overrides))


def dump_scenario(scenario: Scenario) -> str:
    """The resolved scenario as TOML text; :func:`load_scenario` of it gives it back exactly."""
    data = scenario.to_dict()
    head = {k: data.pop(k) for k in ("name", "description")}
    obstacles = data.pop("obstacles", [])
    reference = data.pop("reference", None)
    controller = data.pop("controller", None)
    parts = [tomli_w.dumps(head), tomli_w.dumps(data)]
    if controller is not None:
        parts.append(tomli_w.dumps({"controller": controller}))
    if reference is not None:
        parts.append(tomli_w.dumps({"reference": reference}))
    if obstacles:
        parts.append(tomli_w.dumps({"obstacles": obstacles}))
    return "\n".join(parts)
