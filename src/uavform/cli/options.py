"""Options shared by several commands.

Contract: :func:`controller_option` adds ``--controller FILE.py:NAME`` to a command and
:func:`parse_controllers` turns its values into checked
:class:`~uavform.controllers.loader.ControllerSpec` (a bad one raises
:class:`~uavform.controllers.loader.ControllerLoadError`, which :func:`uavform.cli.main.main`
prints as ``error:`` with exit status 2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import click

from uavform.controllers.loader import ControllerSpec

__all__ = ["controller_option", "parse_controllers"]

F = TypeVar("F", bound=Callable[..., Any])

CONTROLLER_HELP = (
    "Fly your own controller: NAME is a uavform.Controller subclass (or a function returning "
    "one) defined in FILE.py. The file is read once and run in this process and in every "
    "worker; it runs on the numpy reference path. See docs/extending.md."
)


def controller_option(*, multiple: bool = False, extra: str = "") -> Callable[[F], F]:
    """``--controller FILE.py:NAME`` (repeatable when ``multiple``)."""
    return click.option(
        "--controller",
        "controllers" if multiple else "controller",
        multiple=multiple,
        metavar="FILE.py:NAME",
        default=None,
        help=CONTROLLER_HELP + extra,
    )


def parse_controllers(values: Iterable[str]) -> list[ControllerSpec]:
    """Each ``FILE.py:NAME``, read and checked."""
    return [ControllerSpec.parse(v) for v in values]
