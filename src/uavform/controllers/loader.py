"""Loading a user's plug-in — a controller, a vehicle or a world — named on the command line
as ``FILE.py:NAME`` (``--controller``, ``--vehicle``, ``--world``).

Contract: :meth:`PluginSpec.parse` (of :class:`ControllerSpec`, :class:`VehicleSpec`,
:class:`WorldSpec`) reads ``FILE.py:NAME`` and the file's source once, at the boundary (an
unreadable file, a missing name, a name that is no plug-in of its kind: a
:class:`ControllerLoadError` naming the option and the rule). :meth:`PluginSpec.make` executes
that source in a fresh module and returns a new plug-in: ``NAME`` is a subclass of the kind's
base class (called with its parameters, ``[controller.params]`` for a controller) or a function
returning one. The spec holds the source text, not just the path, so it pickles to a sweep's
worker processes and Dask workers, which need no copy of the file. Code is loaded only when a
user names it — on the command line or in Python — never from a scenario or sweep file.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import sys
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Generic, Self, TypeVar, cast

from uavform.controllers.contract import Controller
from uavform.vehicles.contract import Vehicle
from uavform.world.contract import World

__all__ = [
    "BUILT_IN",
    "ControllerLoadError",
    "ControllerSpec",
    "PluginSpec",
    "VehicleSpec",
    "WorldSpec",
    "by_params",
    "check_for",
    "identity_label",
    "identity_of",
    "made_for",
]

#: The kind of object a :class:`PluginSpec` makes.
P = TypeVar("P")

#: The identity of the built-in controller (the one the scenario describes).
BUILT_IN: dict[str, str | None] = {"controller": "paper", "file": None, "source_sha256": None}


class ControllerLoadError(ValueError):
    """``--controller`` (or ``--vehicle``, ``--world``) names no usable plug-in; the message
    says why."""


@dataclass(frozen=True)
class PluginSpec(Generic[P]):
    """A user's plug-in named ``FILE.py:NAME``: ``path`` (the file, for messages),
    ``attribute`` (``NAME``) and ``source`` (the file's text). :attr:`kind` (its option,
    ``--KIND``, and the scenario section of its parameters) and :attr:`base` (the class
    :meth:`make` must return an instance of) are those of each subclass."""

    path: str
    attribute: str
    source: str

    kind: ClassVar[str] = "plug-in"
    base: ClassVar[type] = object

    @classmethod
    def parse(cls, text: str) -> Self:
        """``FILE.py:NAME`` → a spec whose :meth:`make` works (checked once here)."""
        file, sep, name = text.rpartition(":")
        if not sep or not file or not name:
            raise ControllerLoadError(
                f"error: --{cls.kind}: {text!r}: expected FILE.py:NAME (a Python file and the "
                f"name of a {cls.base.__name__} class or factory in it)"
            )
        path = Path(file)
        try:
            source = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ControllerLoadError(
                f"error: --{cls.kind}: {file}: cannot read: {exc.strerror or exc}"
            ) from None
        except UnicodeDecodeError as exc:
            raise ControllerLoadError(
                f"error: --{cls.kind}: {file}: is not UTF-8 text (byte {exc.start}): a Python "
                "file is expected"
            ) from None
        spec = cls(str(path), name, source)
        if not _required(spec._target()):  # else made where its parameters are known
            spec.make()
        return spec

    @property
    def label(self) -> str:
        """``NAME`` of ``FILE.py``, for messages."""
        return f"{self.attribute} of {self.path}"

    @property
    def source_sha256(self) -> str:
        """The first 16 hex digits of the sha256 of the file's text: what tells two versions
        of one controller apart."""
        return hashlib.sha256(self.source.encode()).hexdigest()[:16]

    def display_name(self) -> str:
        """The controller's ``name`` (made with no parameters when it needs none; else its
        class's), for tables."""
        target = self._target()
        if not _required(target):
            return str(getattr(self.make(), "name", self.attribute)) or self.attribute
        return str(getattr(target, "name", self.attribute)) or self.attribute

    @property
    def option(self) -> str:
        """``FILE.py:NAME``, as given on the command line."""
        return f"{self.path}:{self.attribute}"

    def _module(self) -> types.ModuleType:
        digest = hashlib.sha256(self.source.encode()).hexdigest()[:12]
        key = f"uavform_user_{Path(self.path).stem}_{digest}"
        cached = sys.modules.get(key)
        if cached is not None:
            return cached
        module = types.ModuleType(key)
        module.__file__ = self.path
        sys.modules[key] = module  # classes defined in it must be importable by name (pickle)
        try:
            code = compile(self.source, self.path, "exec")
            exec(code, module.__dict__)  # the user asked for this file by name
        except SystemExit as exc:  # the file's exit is not this program's
            del sys.modules[key]
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.path}: called sys.exit({exc.code!r}) while "
                f"loading (a {self.kind} file must only define things)"
            ) from None
        except Exception as exc:
            del sys.modules[key]
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.path}: {type(exc).__name__}: {exc}"
            ) from None
        return module

    def _target(self) -> Any:
        target = getattr(self._module(), self.attribute, None)
        if target is None:
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.path} defines no {self.attribute!r}"
            )
        return target

    def check_params(self, params: Mapping[str, Any]) -> None:
        """Refuse ``params`` (``[KIND.params]``) that ``NAME``'s signature does not take:
        an unknown name (unless it takes ``**kwargs``), a required parameter left out, or a
        value whose type is not the parameter's annotation (``bool``, ``int``, ``float`` —
        which takes an integer too — or ``str``; other annotations are not checked).
        Raises :class:`ControllerLoadError` naming the key."""
        target = self._target()
        if not callable(target):
            if params:
                raise ControllerLoadError(
                    f"error: {self.kind}.params: {self.label} is an instance, not a class or "
                    "factory, so it takes no parameters"
                )
            return
        sig = _signature(target)
        if sig is None:  # no signature to check against
            return
        taken = _named(sig)
        open_ended = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
        names = ", ".join(taken) or "none"
        for key, value in params.items():
            if key not in taken:
                if open_ended:
                    continue
                raise ControllerLoadError(
                    f"error: {self.kind}.params.{key}: {self.label} takes no parameter {key!r} "
                    f"(it takes: {names})"
                )
            want = taken[key].annotation
            if not _fits(value, want):
                raise ControllerLoadError(
                    f"error: {self.kind}.params.{key}: {self.label} takes {key}: "
                    f"{getattr(want, '__name__', want)} (got {type(value).__name__} {value!r})"
                )
        missing = [n for n in _required(target) if n not in params]
        if missing:
            how = (
                f"set {self.kind}.params.{missing[0]} in the scenario, or with --set"
                if self.kind == "controller"
                else "name a function of the file that makes it with them instead"
            )
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.label} needs {', '.join(missing)} ({how})"
                if self.kind != "controller"
                else f"error: {self.kind}.params: {self.label} needs {', '.join(missing)} ({how})"
            )

    def make(self, params: Mapping[str, Any] | None = None) -> P:
        """A new plug-in from ``NAME``: a subclass of :attr:`base` or a function returning
        one, called with the keyword arguments ``params`` (``[KIND.params]``; checked first,
        :meth:`check_params`)."""
        target = self._target()
        params = dict(params or {})
        self.check_params(params)
        try:
            made = target(**params) if callable(target) else target
        except SystemExit as exc:
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.label}: calling it called sys.exit({exc.code!r})"
            ) from None
        except Exception as exc:
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.label}: calling it raised {type(exc).__name__}: {exc}"
            ) from None
        if not isinstance(made, self.base):
            raise ControllerLoadError(
                f"error: --{self.kind}: {self.label} must be a uavform.{self.base.__name__} "
                f"subclass or a function returning one (got {type(made).__name__})"
            )
        return cast(P, made)


@dataclass(frozen=True)
class ControllerSpec(PluginSpec[Controller]):
    """A user's controller, ``--controller FILE.py:NAME``."""

    kind: ClassVar[str] = "controller"
    base: ClassVar[type] = Controller

    def make(self, params: Mapping[str, Any] | None = None) -> Controller:
        """A new controller (see :meth:`PluginSpec.make`), which records the sha256 of its
        file (:attr:`~uavform.Controller.source_sha256`)."""
        made = super().make(params)
        made.source_sha256 = self.source_sha256
        return made


@dataclass(frozen=True)
class VehicleSpec(PluginSpec[Vehicle]):
    """A user's vehicle, ``--vehicle FILE.py:NAME``."""

    kind: ClassVar[str] = "vehicle"
    base: ClassVar[type] = Vehicle


@dataclass(frozen=True)
class WorldSpec(PluginSpec[World]):
    """A user's world, ``--world FILE.py:NAME``."""

    kind: ClassVar[str] = "world"
    base: ClassVar[type] = World


def identity_of(spec: ControllerSpec | None) -> dict[str, str | None]:
    """What flew: ``controller`` (``NAME``, or ``"paper"`` for the built-in one), ``file``
    (``FILE.py`` as given, or ``None``) and ``source_sha256`` (16 hex digits of the file's
    text, or ``None``). Two runs of one identity flew the same code."""
    if spec is None:
        return dict(BUILT_IN)
    return {"controller": spec.attribute, "file": spec.path, "source_sha256": spec.source_sha256}


def identity_label(identity: Mapping[str, Any] | None) -> str:
    """An identity in words, for messages and reports."""
    if identity is None:
        return "an unrecorded controller"
    if identity.get("file") is None:
        return "the built-in controller"
    return (
        f"{identity['controller']} of {identity['file']} "
        f"(source sha256 {identity['source_sha256']})"
    )


def _fits(value: Any, annotation: Any) -> bool:
    """``value`` is of a simple ``annotation`` (bool, int, float, str), or it is not simple."""
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    return True


def _signature(target: Any) -> inspect.Signature | None:
    """The call signature of ``target`` (a class: its constructor's), or ``None`` for an
    instance or a signature that cannot be read."""
    if not callable(target):
        return None
    try:
        return inspect.signature(target, eval_str=True)
    except (TypeError, ValueError, NameError):
        return None


def _named(sig: inspect.Signature) -> dict[str, inspect.Parameter]:
    """The parameters of ``sig`` that a keyword argument can set."""
    keyword = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return {n: p for n, p in sig.parameters.items() if p.kind in keyword}


def _required(target: Any) -> list[str]:
    """The parameters ``target`` cannot be called without (none for an instance, or a
    signature that cannot be read)."""
    sig = _signature(target)
    return [] if sig is None else [n for n, p in _named(sig).items() if p.default is p.empty]


def check_for(spec: ControllerSpec | None, params: Mapping[str, Any]) -> None:
    """Refuse ``params`` (a ``[controller.params]``) that ``spec`` would not take, or any for
    the built-in controller (``spec`` ``None``), which takes none: :class:`ControllerLoadError`."""
    if spec is not None:
        spec.check_params(params)
    elif params:
        raise ControllerLoadError(
            f"error: controller.params: {', '.join(sorted(params))}: set, but the built-in "
            "controller takes no parameters (they are passed to a controller of your own: "
            "--controller FILE.py:NAME)"
        )


def made_for(spec: ControllerSpec | None, params: Mapping[str, Any]) -> Controller | None:
    """The controller that flies a scenario whose ``[controller.params]`` is ``params``:
    ``spec`` made with them, or ``None`` (the built-in one) without a spec (checked first,
    :func:`check_for`)."""
    check_for(spec, params)
    return None if spec is None else spec.make(params)


def by_params(params: Sequence[Mapping[str, Any]]) -> list[tuple[dict[str, Any], list[int]]]:
    """Indices of ``params`` (one ``[controller.params]`` per member of a batch) grouped by
    equal value, in order of first appearance: one controller is made per group."""
    groups: dict[str, tuple[dict[str, Any], list[int]]] = {}
    for i, p in enumerate(params):
        key = json.dumps(p, sort_keys=True)
        groups.setdefault(key, (dict(p), []))[1].append(i)
    return list(groups.values())
