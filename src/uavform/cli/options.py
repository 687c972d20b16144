"""Options shared by several commands.

Contract: :func:`controller_option` adds ``--controller FILE.py:NAME`` to a command and
:func:`parse_controllers` turns its values into checked
:class:`~uavform.controllers.loader.ControllerSpec` (a bad one raises
:class:`~uavform.controllers.loader.ControllerLoadError`, which :func:`uavform.cli.main.main`
prints as ``error:`` with exit status 2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, TypeVar

import click

from uavform.controllers.loader import (
    ControllerLoadError,
    ControllerSpec,
    VehicleSpec,
    WorldSpec,
    by_params,
    check_for,
)

if TYPE_CHECKING:
    from uavform.config.scenario import Scenario

__all__ = [
    "check_params",
    "controller_option",
    "parse_controllers",
    "parse_plugins",
    "plugin_option",
]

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


PLUGIN_HELP = {
    "vehicle": "Fly your own vehicle: NAME is a uavform.Vehicle subclass (or a function "
    "returning one) defined in FILE.py; the runs fly on the numpy path. See docs/extending.md.",
    "world": "Fly in your own world: NAME is a uavform.World subclass (or a function returning "
    "one) defined in FILE.py; it replaces the scenario's obstacles, and the runs fly on the "
    "numpy path. See docs/extending.md.",
}


def plugin_option(kind: str) -> Callable[[F], F]:
    """``--vehicle FILE.py:NAME`` or ``--world FILE.py:NAME``."""
    return click.option(
        f"--{kind}", kind, metavar="FILE.py:NAME", default=None, help=PLUGIN_HELP[kind]
    )


def parse_plugins(
    vehicle: str | None, world: str | None
) -> tuple[VehicleSpec | None, WorldSpec | None]:
    """The ``--vehicle`` and ``--world`` values (``FILE.py:NAME`` or ``None``), read and
    checked."""
    return (
        None if vehicle is None else VehicleSpec.parse(vehicle),
        None if world is None else WorldSpec.parse(world),
    )


def parse_controllers(values: Iterable[str]) -> list[ControllerSpec]:
    """Each ``FILE.py:NAME``, read and checked."""
    return [ControllerSpec.parse(v) for v in values]


def check_params(
    specs: Iterable[ControllerSpec | None], scenarios: Iterable[Scenario], where: str = ""
) -> None:
    """Refuse, before any run, a ``[controller.params]`` of ``scenarios`` that a controller of
    ``specs`` (``None``: the built-in one, which takes none) would not take; ``where`` names
    the file in the message."""
    distinct = by_params([sc.controller.params for sc in scenarios])
    for spec in specs:
        for params, _ in distinct:
            try:
                check_for(spec, params)
            except ControllerLoadError as exc:
                if not where:
                    raise
                detail = str(exc).removeprefix("error: ")
                raise ControllerLoadError(f"error: {where}: {detail}") from None
