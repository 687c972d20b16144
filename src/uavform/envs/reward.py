"""The learning environments' reward, termination and episode outcome.

Contract: after every step, :func:`reward_terms` gives each member's reward terms from the
sample it reached (docs/learning.md, "Reward"), each ``(B,)`` and dimensionless, over the UAVs
that fly (``n`` of them, ``n_p`` pairs):

- ``progress``: the mean advance of the UAVs that fly along the leader's course this step,
  over ``v_ref Δt`` (about 1 at the reference speed);
- ``tracking``: ``−(1/n) Σ_i min(‖p_i − p_i^d‖ / reach, 1)``;
- ``separation``: ``−(1/n) Σ_{pairs} max(0, 1 − d_im / d_col)`` (the pairs of UAVs present,
  a failed one that holds its course among them);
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

__all__ = ["TERMS", "Outcome", "Weights", "failed", "reward_terms"]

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


def failed(contact: Mask, separation: Array, floor: Array) -> Mask:
    """Which members end their episode: ``contact`` ``(B,)`` (a flying UAV's clearance ≤ 0),
    or a minimum ``separation`` m ``(B,)`` (``NaN``: fewer than two UAVs) below ``floor`` m
    ``(B,)``."""
    out: Mask = contact | (np.where(np.isnan(separation), np.inf, separation) < floor)
    return out


def reward_terms(
    P: BatchParams,
    sums: Array,
    moved: tuple[Array, Array, Mask, Array],
    ended: Mask,
) -> dict[str, Array]:
    """The reward terms ``(B,)`` of a step (see the module docstring) from the sums of the
    sample it reached, ``(B, len(SUMS))`` (:func:`uavform.envs.observation.observe`);
    ``moved``: the positions before and after the step m ``(B, N, 3)``, the UAVs that flew
    through it (at both samples) ``(B, N)`` and the course tangent at its start ``(B, 3)`` —
    the progress is their mean advance along it, so that a UAV failing changes no centre;
    ``ended``: the members that failed here."""
    n = np.maximum(sums[:, 4], 1.0)
    before, after, both, tangent = moved
    along = ((after - before) * tangent[:, None, :]).sum(axis=-1)
    advance = np.where(both, along, 0.0).sum(axis=1) / np.maximum(both.sum(axis=1), 1)
    return {
        "progress": advance / (P.v_ref * P.dt),
        "tracking": -sums[:, 1] / n,
        "separation": -sums[:, 0] / n,
        "clearance": -sums[:, 2] / n,
        "effort": -sums[:, 3] / n,
        "failure": -ended.astype(np.float64),
    }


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
    def start(cls, contact: Mask, separation: Array) -> Outcome:
        """At sample 0, where ``contact`` and the minimum ``separation`` m are these
        ``(B,)``."""
        B = contact.shape[0]
        out = cls(np.zeros(B), np.zeros(B, dtype=np.int64), np.zeros(B, dtype=bool),
                  np.full(B, np.inf))  # fmt: skip
        out.see(np.arange(B), contact, separation)
        return out

    def see(self, rows: NDArray[np.int64], contact: Mask, separation: Array) -> None:
        """Fold a sample's ``contact`` and minimum ``separation`` ``(B,)`` into members
        ``rows``."""
        sep = np.where(np.isnan(separation), np.inf, separation)
        self.contact[rows] |= contact[rows]
        self.min_separation[rows] = np.minimum(self.min_separation[rows], sep[rows])

    def reset(self, rows: NDArray[np.int64], contact: Mask, separation: Array) -> None:
        """Members ``rows`` start a new episode at a sample of these ``contact`` and
        ``separation``."""
        self.ret[rows], self.length[rows] = 0.0, 0
        self.contact[rows], self.min_separation[rows] = False, np.inf
        self.see(rows, contact, separation)

    def success(self, d_col: Array, terminated: Mask) -> Mask:
        """Reached the end without contact, with every separation above ``d_col`` m
        ``(B,)`` (the sweeps' ``no_contact`` and ``separation`` criteria), not failed."""
        out: Mask = ~terminated & ~self.contact & (self.min_separation > d_col)
        return out
