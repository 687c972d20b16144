"""The ``[controller]`` options of a batch of scenarios, as arrays.

Contract: :class:`VariantParams` holds the numbers of every member's ``[controller]``
section, axis ``B`` first, and says whether every option is off (:attr:`VariantParams.plain`),
in which case the engine may run the compiled plain model. Nothing here computes physics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.controller_options import SWITCHING_CODES
from uavform.config.scenario import Scenario

__all__ = ["VariantParams"]

Array = NDArray[np.float64]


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
        """True when every option of every member is off (the plain model (docs/model.md))."""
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
