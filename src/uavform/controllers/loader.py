"""Loading a user's controller named on the command line as ``FILE.py:NAME``.

Contract: :meth:`ControllerSpec.parse` reads ``FILE.py:NAME`` and the file's source once,
at the boundary (an unreadable file, a missing name, a name that is no controller: a
:class:`ControllerLoadError` naming the option and the rule). :meth:`ControllerSpec.make`
executes that source in a fresh module and returns a new controller: ``NAME`` is a
:class:`~uavform.Controller` subclass (called with no arguments) or a function returning a
controller. The spec holds the source text, not just the path, so it pickles to a sweep's
worker processes and Dask workers, which need no copy of the file. Code is loaded only when a
user names it — on the command line or in Python — never from a scenario or sweep file.
"""

from __future__ import annotations

import hashlib
import sys
import types
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uavform.controllers.contract import Controller

__all__ = ["BUILT_IN", "ControllerLoadError", "ControllerSpec", "identity_label", "identity_of"]

#: The identity of the built-in controller (the one the scenario describes).
BUILT_IN: dict[str, str | None] = {"controller": "paper", "file": None, "source_sha256": None}


class ControllerLoadError(ValueError):
    """``--controller`` names no usable controller; the message says why."""


@dataclass(frozen=True)
class ControllerSpec:
    """A user's controller: ``path`` (the file, for messages), ``attribute`` (``NAME``) and
    ``source`` (the file's text)."""

    path: str
    attribute: str
    source: str

    @classmethod
    def parse(cls, text: str) -> ControllerSpec:
        """``FILE.py:NAME`` → a spec whose :meth:`make` works (checked once here)."""
        file, sep, name = text.rpartition(":")
        if not sep or not file or not name:
            raise ControllerLoadError(
                f"error: --controller: {text!r}: expected FILE.py:NAME (a Python file and the "
                "name of a Controller class or factory in it)"
            )
        path = Path(file)
        try:
            source = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ControllerLoadError(
                f"error: --controller: {file}: cannot read: {exc.strerror or exc}"
            ) from None
        except UnicodeDecodeError as exc:
            raise ControllerLoadError(
                f"error: --controller: {file}: is not UTF-8 text (byte {exc.start}): a Python "
                "file is expected"
            ) from None
        spec = cls(str(path), name, source)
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
                f"error: --controller: {self.path}: called sys.exit({exc.code!r}) while "
                "loading (a controller file must only define things)"
            ) from None
        except Exception as exc:
            del sys.modules[key]
            raise ControllerLoadError(
                f"error: --controller: {self.path}: {type(exc).__name__}: {exc}"
            ) from None
        return module

    def make(self) -> Controller:
        """A new controller from ``NAME``: a subclass of :class:`Controller` called with no
        arguments, or a function returning a :class:`Controller`."""
        module = self._module()
        target = getattr(module, self.attribute, None)
        if target is None:
            raise ControllerLoadError(
                f"error: --controller: {self.path} defines no {self.attribute!r}"
            )
        try:
            made = target() if callable(target) else target
        except SystemExit as exc:
            raise ControllerLoadError(
                f"error: --controller: {self.label}: calling it called sys.exit({exc.code!r})"
            ) from None
        except Exception as exc:
            raise ControllerLoadError(
                f"error: --controller: {self.label}: calling it raised {type(exc).__name__}: {exc}"
            ) from None
        if not isinstance(made, Controller):
            raise ControllerLoadError(
                f"error: --controller: {self.label} must be a uavform.Controller subclass or a "
                f"function returning one (got {type(made).__name__})"
            )
        return made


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
