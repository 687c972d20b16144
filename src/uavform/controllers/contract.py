"""The contract of a formation controller: what it is told, and what it answers.

Contract: a :class:`Controller` drives ``B`` formations of ``N`` UAVs at once (batch axis
first, time not included; SI units; padding UAV slots of smaller members are marked by
``Setup.params.uav_mask`` and must get a finite command, which the engine ignores). Each
sample ``k`` the engine calls, in this order (docs/model.md, "The sample step"):

1. :meth:`Controller.reference` with the true :class:`FormationState` — the formation's
   *reference*: the virtual leader's velocity, the mode χ and the active offsets. This part is
   computed centrally (the virtual leader is computed, not sensed). The default flies the
   leader straight at ``v_ref`` in the V-shape.
2. :meth:`Controller.command` with each UAV's :class:`Observation` — its own state, its views
   of the others and of the leader (exact, or noisy, delayed and lossy under
   ``[disturbances]``) and the world — and the reference. It returns a :class:`Command`:
   accelerations ``(B, N, 3)`` m/s², and named diagnostics that the engine records.

:meth:`Controller.reset` is called once before sample 0 of every batch with the
:class:`Setup`; a controller keeps whatever state it carries from sample to sample on
itself, so one instance drives one batch at a time. The engine then applies failures
(a failed UAV gets no command), adds wind, and lets the vehicle advance the state.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.model.geometry import offsets_to_world
from uavform.model.leader import centre_error
from uavform.model.routes import Course
from uavform.world.contract import Frame, World

if TYPE_CHECKING:
    from uavform.config.scenario import Scenario

__all__ = [
    "Command",
    "CommandError",
    "Controller",
    "FormationState",
    "Observation",
    "Reference",
    "Setup",
    "active_centre_error",
    "checked_accel",
]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


@dataclass(frozen=True)
class Setup:
    """What a controller may read once per batch.

    ``scenarios``: the ``B`` validated scenarios (every gain, offset and option);
    ``params``: the same numbers stacked batch first and padded (``uav_mask`` ``(B, N)``,
    gains ``(B,)``, offsets ``(B, N, 3)`` m — see :class:`~uavform.config.batch.BatchParams`);
    ``world``: the obstacles.
    """

    scenarios: Sequence[Scenario]
    params: BatchParams
    world: World

    @property
    def frame(self) -> Frame:
        """The leader frame ``(d_f, d_r, d_u)`` of the heading, each ``(B, 3)`` (on a route,
        the frame at its start: each sample's is :attr:`FormationState.course`)."""
        return self.params.d_f, self.params.d_r, self.params.d_u


@dataclass(frozen=True)
class FormationState:
    """The true state at sample ``k``, for the reference.

    ``k`` the sample index; ``t`` s ``(B,)``; ``position`` m and ``velocity`` m/s
    ``(B, N, 3)``; ``leader_position`` m ``(B, 3)``; ``active`` ``(B, N)``: the real UAVs
    that still fly (not failed); ``course``: where the leader is along its route — the leader
    frame at this sample, the tangent, the arc length flown and the turn rate (``None``:
    straight along the heading, :attr:`Setup.frame`; see :meth:`course_in`).
    """

    k: int
    t: Array
    position: Array
    velocity: Array
    leader_position: Array
    active: Mask
    course: Course | None = None

    def course_in(self, setup: Setup) -> Course:
        """The :attr:`course`, or straight along the heading of ``setup`` when there is
        none."""
        return self.course if self.course is not None else Course.straight(*setup.frame)


@dataclass(frozen=True)
class Reference:
    """The formation's reference at sample ``k``.

    ``mode`` χ ``(B,)`` bool (True: single file); ``offset_leader`` the active offsets O(k)
    m, leader frame, ``(B, N, 3)``; ``offset`` the same in the world frame; ``leader_velocity``
    ``v_l`` m/s ``(B, 3)`` (the engine advances the leader with it: straight on, or along its
    route by ``v_l``'s component along the tangent); ``centre_error`` ``e_c`` m ``(B,)``;
    ``slot_velocity`` m/s ``(B, N, 3)``: the desired velocity of each UAV where it is not
    ``v_l`` (a slot that turns with the frame; ``None``: ``v_l`` for all, eq. 8). The desired
    position of UAV ``i`` is ``p_l + o_i``.
    """

    mode: Mask
    offset_leader: Array
    offset: Array
    leader_velocity: Array
    centre_error: Array
    slot_velocity: Array | None = None


@dataclass(frozen=True)
class Observation:
    """What every UAV knows at sample ``k`` (``[b, i]``: UAV ``i`` of member ``b``).

    ``position`` m, ``velocity`` m/s ``(B, N, 3)``: each UAV's measure of its own state;
    ``neighbour_position`` m, ``neighbour_velocity`` m/s ``(B, N, N, 3)``: ``[b, i, m]`` what
    UAV ``i`` holds of UAV ``m`` (a read-only broadcast view when exact: do not write to it);
    ``neighbour_mask`` ``(B, N, N)``: the pairs ``(i, m)`` that count (``i ≠ m``, both real,
    ``m`` still present); ``leader_position`` m,
    ``leader_velocity`` m/s ``(B, N, 3)``: what UAV ``i`` holds of the virtual leader;
    ``active`` ``(B, N)``: the UAVs that fly; ``t`` s ``(B,)``; ``world`` the obstacles
    (exact); ``exact``: every view is the true state.
    """

    k: int
    t: Array
    position: Array
    velocity: Array
    neighbour_position: Array
    neighbour_velocity: Array
    neighbour_mask: Mask
    leader_position: Array
    leader_velocity: Array
    active: Mask
    world: World
    exact: bool


class CommandError(ValueError):
    """A controller's :class:`Command` that the engine cannot fly (its ``accel`` not
    ``(B, N, 3)``): the controller's fault, reported with its name."""


def checked_accel(name: str, accel: object, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``accel`` as float64 when it has ``shape`` ``(B, N, 3)``, else :class:`CommandError`
    naming the controller ``name`` (no broadcasting: a ``(B, 1, 3)`` command for ``N`` UAVs
    is refused, not copied to each)."""
    try:
        u = np.asarray(accel, dtype=np.float64)
    except (TypeError, ValueError):
        raise CommandError(
            f"the controller {name!r} returned a command that is not an array of numbers"
        ) from None
    if u.shape != shape:
        raise CommandError(
            f"the controller {name!r} returned a command of shape {u.shape}; the engine "
            f"flies (B, N, 3) = {shape}: one acceleration per member and UAV"
        )
    return u


@dataclass(frozen=True)
class Command:
    """A controller's answer at sample ``k``.

    ``accel``: the commanded accelerations ``u_i(k)`` m/s² ``(B, N, 3)``. ``diagnostics``:
    named arrays the engine records beside the run, each ``(B,)``, ``(B, N)`` or
    ``(B, N, 3)``. The name ``"tracking"`` ``(B, N, 3)`` m/s² is read by the stall measure
    (a UAV is stalled when its command is small next to its tracking term); without it the
    engine uses eq. 8 on the true state.
    """

    accel: Array
    diagnostics: Mapping[str, NDArray[Any]] = field(default_factory=dict)


class Controller(ABC):
    """A formation controller for a batch (see the module docstring).

    Subclasses set :attr:`name` (shown in reports and comparisons) and implement
    :meth:`command`; they override :meth:`reference` to shape the leader and the offsets,
    and :meth:`reset` (calling ``super().reset(setup)``) to set up per-batch state.
    """

    #: Shown in reports, comparisons and provenance; a subclass that sets none gets its class
    #: name.
    name: ClassVar[str] = "controller"

    #: 16 hex digits of the sha256 of the file the controller was loaded from, set by
    #: :meth:`~uavform.controllers.loader.ControllerSpec.make` (``--controller``); recorded in
    #: a run's provenance as ``controller_source``. ``None`` for a controller made in Python.
    source_sha256: str | None = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__ and not any(
            "name" in base.__dict__ for base in cls.__mro__[1:] if base is not Controller
        ):
            cls.name = cls.__name__

    setup: Setup

    def reset(self, setup: Setup) -> None:
        """Begin a batch: called once, before sample 0. Stores ``setup``."""
        self.setup = setup

    def reference(self, state: FormationState) -> Reference:
        """The formation's reference at sample ``state.k``: the default keeps the V-shape
        (in the leader frame of the sample) and flies the leader along its course at
        ``v_ref`` (no mode switch, no adaptation)."""
        P = self.setup.params
        course = state.course_in(self.setup)
        o = offsets_to_world(P.v_shape, *course.frame)
        return Reference(
            mode=np.zeros(P.batch, dtype=bool),
            offset_leader=P.v_shape,
            offset=o,
            leader_velocity=P.v_ref[:, None] * course.tangent,
            centre_error=active_centre_error(state, o),
        )

    @abstractmethod
    def command(self, obs: Observation, ref: Reference) -> Command:
        """Commanded accelerations at sample ``obs.k`` (see :class:`Command`)."""


def active_centre_error(state: FormationState, offset: Array) -> Array:
    """``e_c`` m ``(B,)`` of the active UAVs (eq. 2), 0 where none is active."""
    with np.errstate(invalid="ignore", divide="ignore"):
        e_c = centre_error(state.position, state.leader_position, offset, state.active)
    return np.asarray(np.where(state.active.any(axis=1), e_c, 0.0))
