"""The ``[controller]`` scenario section: controller variants beyond the paper, all off by default.

Contract: :class:`ControllerOptions` is the validated section (one field per concern, a unit on
each); :class:`~uavform.config.controller_batch.VariantParams` holds the same numbers for a
batch. Nothing here computes physics; the variants themselves are options of
:class:`~uavform.controllers.PaperController` and its wrappers.
"""

from __future__ import annotations

import importlib.util
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

__all__ = ["SWITCHING_CODES", "ControllerOptions"]

Array = NDArray[np.float64]

#: ``switching`` value → the integer code held in :attr:`VariantParams.switching`.
SWITCHING_CODES = {"paper": 0, "fixed-v": 1, "single-file": 2}


class ControllerOptions(BaseModel):
    """Controller variants (see docs/scenario.md and docs/model.md); the defaults are docs/model.md.

    ``switching``: ``paper`` (the flag decides), ``fixed-v`` (never single file) or
    ``single-file`` (always). ``detection``: ``leader`` (docs/model.md, eqs. 4–5) or
    ``formation-aware`` (held until every UAV has passed the flagged obstacles by
    ``release_margin`` m, then for ``hold_time`` s more). ``accel_max`` (m/s², ``None`` = off)
    clamps ``‖u_i‖``. ``escape_gain`` (1, 0 = off) adds the tangential escape term.
    ``safety_filter = "cbf"`` replaces the APF terms by a CBF-QP filter on the tracking command
    with margin ``cbf_margin`` (m), pair distance ``cbf_pair_distance`` (m, ``None`` =
    ``control.d_col``), gains ``cbf_k1`` (1/s) and ``cbf_k0`` (1/s²) and sensing radius
    ``cbf_range`` (m). ``params``: the keyword arguments a user's controller (``--controller
    FILE.py:NAME``) is called with, checked against its signature where it is made
    (:meth:`~uavform.controllers.loader.ControllerSpec.make`); the built-in controller takes
    none.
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
        "none", description="none: APF (docs/model.md); cbf: CBF-QP filter instead of the APF terms"
    )
    escape_gain: float = Field(0.0, ge=0, description="escape-term gain k_esc, 1 (0: off)")
    cbf_margin: float = Field(1.0, ge=0, description="CBF obstacle margin δ beyond ρ_j, m")
    cbf_pair_distance: float | None = Field(
        None, gt=0, description="CBF pair distance d_s, m (None: control.d_col)"
    )
    cbf_k1: float = Field(4.0, gt=0, description="CBF gain k1 on ḣ, 1/s")
    cbf_k0: float = Field(4.0, gt=0, description="CBF gain k0 on h, 1/s²")
    cbf_range: float = Field(50.0, gt=0, description="CBF sensing radius, m")
    params: dict[str, bool | int | float | str] = Field(
        default_factory=dict,
        description="keyword arguments of a controller of your own (--controller FILE.py:NAME),"
        " checked against its signature; the built-in controller takes none",
    )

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
        """True when every option is off: the scenario runs exactly docs/model.md."""
        return (
            self.switching == "paper"
            and self.detection == "leader"
            and self.accel_max is None
            and self.escape_gain == 0.0
            and self.safety_filter == "none"
        )
