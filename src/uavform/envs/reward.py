"""The learning environments' reward, termination and episode outcome.

Contract: after every step, :func:`reward_terms` gives each member's reward terms from the
sample it reached (docs/learning.md, "Reward"), each ``(B,)`` and dimensionless, over the UAVs
that fly (``n`` of them, ``n_p`` pairs):

- ``progress``: the formation centre's advance along the leader's course this step, over
  ``v_ref Δt`` (about 1 at the reference speed);
- ``tracking``: ``−(1/n) Σ_i min(‖p_i − p_i^d‖ / reach, 1)``;
- ``separation``: ``−(1/n) Σ_{pairs} max(0, 1 − d_im / d_col)``;
- ``clearance``: ``−(1/n) Σ_i min(max(0, 1 − c_i / margin), 2)``;
- ``effort``: ``−(1/n) Σ_i ‖u_i‖ / action_scale`` (the command flown);
- ``failure``: ``−1`` on the step that ends the episode by :func:`failed`, else 0.

The reward is ``Σ weight · term`` (:class:`Weights`). :func:`failed` ends an episode on
contact (a UAV's clearance ≤ 0) or when the separation collapses below a floor;
:class:`Outcome` keeps what the episode's success is judged on.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.engine.sample import Sample

__all__ = ["TERMS", "Outcome", "Weights", "centre", "failed", "reward_terms"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: The reward terms, in the order docs/learning.md lists them.
TERMS = ("progress", "tracking", "separation", "clearance", "effort", "failure")


@dataclass(frozen=True)
class Weights:
    """The weight of each reward term (see the module docstring); any may be 0."""

    progress: float = 1.0
    tracking: float = 0.5
    separation: float = 2.0
    clearance: float = 2.0
    effort: float = 0.02
    failure: float = 20.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value):
                raise ValueError(f"`weights.{f.name}` must be a finite number (got {value})")

    @classmethod
    def of(cls, weights: Weights | dict[str, float] | None) -> Weights:
        """``weights`` as :class:`Weights` (a mapping names some of them; ``None``: all
        defaults); unknown names are refused."""
        if weights is None:
            return cls()
        if isinstance(weights, Weights):
            return weights
        unknown = sorted(set(weights) - set(TERMS))
        if unknown:
            raise ValueError(
                f"`weights`: unknown term {unknown[0]!r} (the terms: {', '.join(TERMS)})"
            )
        return cls(**{k: float(v) for k, v in weights.items()})

    def total(self, terms: dict[str, Array]) -> Array:
        """``Σ weight · term`` ``(B,)``."""
        out = np.zeros_like(terms[TERMS[0]])
        for name in TERMS:
            out = out + getattr(self, name) * terms[name]
        return out


def centre(p: Array, active: Mask) -> Array:
    """The centre of the UAVs that fly, m ``(B, 3)`` (0 where none does)."""
    count = np.maximum(active.sum(axis=1), 1)[:, None]
    out: Array = np.where(active[..., None], p, 0.0).sum(axis=1) / count
    return out


def failed(s: Sample, active: Mask, floor: Array) -> tuple[Mask, Mask]:
    """Which members end their episode at sample ``s``: ``contact`` (a flying UAV's clearance
    ≤ 0) and ``collapse`` (minimum separation below ``floor`` m ``(B,)``), each ``(B,)``."""
    contact = np.any(active & (s.clearance <= 0.0), axis=1)
    with np.errstate(invalid="ignore"):
        collapse = np.nan_to_num(s.min_separation, nan=np.inf) < floor
    return contact, collapse


def reward_terms(
    P: BatchParams,
    state: tuple[Array, Array, Array, Mask],
    s: Sample,
    before: tuple[Array, Array],
    scales: tuple[float, float, float],
    ended: Mask,
    overlap: Array,
) -> dict[str, Array]:
    """The reward terms ``(B,)`` of the step that reached sample ``s`` (see the module
    docstring). ``state``: ``(p m (B, N, 3), p_l m (B, 3), command m/s² (B, N, 3), active
    (B, N))`` — the positions reached and the command that was flown; ``before``: the
    formation centre m ``(B, 3)`` and the course tangent ``(B, 3)`` at the step's start;
    ``scales``: ``(reach m, clearance margin m, action scale m/s²)``; ``ended``: the members
    that failed here; ``overlap``: the close pairs' overlap reached
    (:func:`uavform.envs.observation.observe`)."""
    p, p_l, command, active = state
    reach, margin, accel = scales
    n = np.maximum(active.sum(axis=1), 1)
    slot_error = np.linalg.norm(p - (p_l[:, None, :] + s.offset), axis=-1)
    c0, tangent = before
    moved = np.einsum("bi,bi->b", centre(p, active) - c0, tangent)
    progress = moved / (P.v_ref * P.dt)
    return {
        "progress": progress,
        "tracking": -_mean(np.minimum(slot_error / reach, 1.0), active, n),
        "separation": -overlap / n,
        "clearance": -_mean(np.clip(1.0 - s.clearance / margin, 0.0, 2.0), active, n),
        "effort": -_mean(np.linalg.norm(command, axis=-1) / accel, active, n),
        "failure": -ended.astype(np.float64),
    }


def _mean(x: Array, active: Mask, n: NDArray[np.int64]) -> Array:
    """``(1/n) Σ_i x_i`` over the flying UAVs, ``(B,)``."""
    out: Array = np.where(active, x, 0.0).sum(axis=1) / n
    return out


@dataclass
class Outcome:
    """What each member's episode has done so far, ``(B,)`` each: the return, the steps,
    whether a UAV touched an obstacle, the smallest separation m (``+inf``: fewer than two
    UAVs), and how it ended."""

    ret: Array
    length: NDArray[np.int64]
    contact: Mask
    min_separation: Array

    @classmethod
    def start(cls, s: Sample, active: Mask) -> Outcome:
        """At sample 0 of ``s``."""
        B = active.shape[0]
        out = cls(np.zeros(B), np.zeros(B, dtype=np.int64), np.zeros(B, dtype=bool),
                  np.full(B, np.inf))  # fmt: skip
        out.see(np.arange(B), s, active)
        return out

    def see(self, rows: NDArray[np.int64], s: Sample, active: Mask) -> None:
        """Fold sample ``s`` into members ``rows``."""
        touch = np.any(active & (s.clearance <= 0.0), axis=1)
        sep = np.nan_to_num(s.min_separation, nan=np.inf)
        self.contact[rows] |= touch[rows]
        self.min_separation[rows] = np.minimum(self.min_separation[rows], sep[rows])

    def reset(self, rows: NDArray[np.int64], s: Sample, active: Mask) -> None:
        """Members ``rows`` start a new episode at sample ``s``."""
        self.ret[rows], self.length[rows] = 0.0, 0
        self.contact[rows], self.min_separation[rows] = False, np.inf
        self.see(rows, s, active)

    def success(self, d_col: Array, terminated: Mask) -> Mask:
        """Reached the end without contact, with every separation above ``d_col`` m
        ``(B,)`` (the sweeps' ``no_contact`` and ``separation`` criteria), not failed."""
        out: Mask = ~terminated & ~self.contact & (self.min_separation > d_col)
        return out
