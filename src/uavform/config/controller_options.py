"""The ``[controller]`` scenario section: controller variants beyond the paper, all off by default.

Contract: :class:`ControllerOptions` is the validated section (one field per concern, a unit on
each); :class:`VariantParams` holds the same numbers for a batch, axis ``B`` first, and says
whether every option is off (:attr:`VariantParams.plain`), in which case the engine runs plain
SPEC §1. Nothing here computes physics; the variants themselves are in
:mod:`uavform.controllers.variant_hooks` and the modules it calls.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

if TYPE_CHECKING:
    from uavform.config.scenario import Scenario

__all__ = ["SWITCHING_CODES", "ControllerOptions", "VariantParams"]

Array = NDArray[np.float64]

#: ``switching`` value → the integer code held in :attr:`VariantParams.switching`.
SWITCHING_CODES = {"paper": 0, "fixed-v": 1, "single-file": 2}


class ControllerOptions(BaseModel):
    """Controller variants (see docs/scenario.md and docs/model.md); the defaults are SPEC §1.

    ``switching``: ``paper`` (the flag decides), ``fixed-v`` (never single file) or
    ``single-file`` (always). ``detection``: ``leader`` (SPEC, eqs. 4–5) or
    ``formation-aware`` (held until every UAV has passed the flagged obstacles by
    ``release_margin`` m, then for ``hold_time`` s more). ``accel_max`` (m/s², ``None`` = off)
    clamps ``‖u_i‖``. ``escape_gain`` (1, 0 = off) adds the tangential escape term.
    ``safety_filter = "cbf"`` replaces the APF terms by a CBF-QP filter on the tracking command
    with margin ``cbf_margin`` (m), pair distance ``cbf_pair_distance`` (m, ``None`` =
    ``control.d_col``), gains ``cbf_k1`` (1/s) and ``cbf_k0`` (1/s²) and sensing radius
    ``cbf_range`` (m).
    """

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False, frozen=True)

    switching: Literal["paper", "fixed-v", "single-file"] = Field(
        "paper", description="formation switching: the flag, never, or always single file"
    )
    detection: Literal["leader", "formation-aware"] = Field(
        "leader", description="restricted-space flag: leader only, or held for the formation"
    )
    release_margin: float = Field(
        5.0, ge=0, description="formation-aware: distance past a flagged obstacle's far side, m"
    )
    hold_time: float = Field(
        0.5, ge=0, description="formation-aware: time the release must hold before the V, s"
    )
    accel_max: float | None = Field(None, gt=0, description="bound on ‖u_i‖, m/s² (None: off)")
    safety_filter: Literal["none", "cbf"] = Field(
        "none", description="none: APF (SPEC); cbf: CBF-QP filter instead of the APF terms"
    )
    escape_gain: float = Field(0.0, ge=0, description="escape-term gain k_esc, 1 (0: off)")
    cbf_margin: float = Field(1.0, ge=0, description="CBF obstacle margin δ beyond ρ_j, m")
    cbf_pair_distance: float | None = Field(
        None, gt=0, description="CBF pair distance d_s, m (None: control.d_col)"
    )
    cbf_k1: float = Field(4.0, gt=0, description="CBF gain k1 on ḣ, 1/s")
    cbf_k0: float = Field(4.0, gt=0, description="CBF gain k0 on h, 1/s²")
    cbf_range: float = Field(50.0, gt=0, description="CBF sensing radius, m")

    @field_validator("safety_filter")
    @classmethod
    def _solver_installed(cls, value: str) -> str:
        if value == "cbf" and importlib.util.find_spec("osqp") is None:
            raise ValueError("'cbf' needs the optional package osqp (pip install 'uavform[cbf]')")
        return value

    @field_validator("escape_gain")
    @classmethod
    def _escape_needs_apf(cls, value: float, info: ValidationInfo) -> float:
        if value > 0 and info.data.get("safety_filter", "none") != "none":
            raise ValueError(
                "must be 0 when safety_filter is not 'none' (the escape term turns the APF "
                "repulsion, which the filter replaces)"
            )
        return value

    @property
    def plain(self) -> bool:
        """True when every option is off: the scenario runs exactly SPEC §1."""
        return (
            self.switching == "paper"
            and self.detection == "leader"
            and self.accel_max is None
            and self.escape_gain == 0.0
            and self.safety_filter == "none"
        )


@dataclass(frozen=True)
class VariantParams:
    """The ``[controller]`` numbers of ``B`` scenarios, batch axis first.

    ``switching`` ``(B,)`` int (:data:`SWITCHING_CODES`); ``formation_aware`` and ``cbf``
    ``(B,)`` bool; ``release_margin`` m, ``hold_time`` s, ``accel_max`` m/s² (``inf`` = off),
    ``escape_gain`` 1, ``cbf_margin`` m, ``cbf_pair_distance`` m, ``cbf_k1`` 1/s,
    ``cbf_k0`` 1/s², ``cbf_range`` m: ``(B,)`` float.
    """

    switching: NDArray[np.int64]
    formation_aware: NDArray[np.bool_]
    release_margin: Array
    hold_time: Array
    accel_max: Array
    escape_gain: Array
    cbf: NDArray[np.bool_]
    cbf_margin: Array
    cbf_pair_distance: Array
    cbf_k1: Array
    cbf_k0: Array
    cbf_range: Array

    @property
    def plain(self) -> bool:
        """True when every option of every member is off (plain SPEC §1)."""
        return bool(
            not self.switching.any()
            and not self.formation_aware.any()
            and np.isinf(self.accel_max).all()
            and not self.escape_gain.any()
            and not self.cbf.any()
        )

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario]) -> VariantParams:
        """Stack the ``[controller]`` sections of ``scenarios`` (see the class docstring)."""
        opts = [s.controller for s in scenarios]

        def col(values: Sequence[float]) -> Array:
            return np.array(values, dtype=np.float64)

        return cls(
            switching=np.array([SWITCHING_CODES[o.switching] for o in opts], dtype=np.int64),
            formation_aware=np.array([o.detection == "formation-aware" for o in opts]),
            release_margin=col([o.release_margin for o in opts]),
            hold_time=col([o.hold_time for o in opts]),
            accel_max=col([np.inf if o.accel_max is None else o.accel_max for o in opts]),
            escape_gain=col([o.escape_gain for o in opts]),
            cbf=np.array([o.safety_filter == "cbf" for o in opts]),
            cbf_margin=col([o.cbf_margin for o in opts]),
            cbf_pair_distance=col(
                [
                    s.control.d_col if o.cbf_pair_distance is None else o.cbf_pair_distance
                    for o, s in zip(opts, scenarios, strict=True)
                ]
            ),
            cbf_k1=col([o.cbf_k1 for o in opts]),
            cbf_k0=col([o.cbf_k0 for o in opts]),
            cbf_range=col([o.cbf_range for o in opts]),
        )
