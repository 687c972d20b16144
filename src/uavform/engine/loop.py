"""The sample-by-sample loop of SPEC §1 over a batch of scenarios, and its recording.

Contract: :func:`run_batch` advances ``B`` scenarios together — members may differ in UAV
count, obstacles, gains, heading, ``Δt`` and duration (padded and masked, see
:class:`~uavform.config.batch.BatchParams`) — through a *backend* that computes one sample
(``numpy``: :mod:`uavform.engine.step_numpy`, the reference; ``numba``: the compiled kernels).
It records every ``every``-th sample (or none) and accumulates the measures from every sample
on the fly. :func:`simulate` is a batch of one: there is no second copy of the physics.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.scenario import Scenario
from uavform.controllers.variant_hooks import VariantHooks
from uavform.disturbances.disturbed import Disturbed
from uavform.engine.step_numpy import Sample
from uavform.model.forces import tracking_term
from uavform.model.geometry import offsets_to_world
from uavform.results.metrics import MetricsAccumulator, SampleMeasures, UavReducer, close_pairs
from uavform.results.run import Run

__all__ = [
    "BACKENDS",
    "Recording",
    "run_batch",
    "runs_from_recording",
    "simulate",
    "simulate_batch",
]

Array = NDArray[np.float64]

#: Called as ``progress(done, total)`` every few hundred samples.
Progress = Callable[[int, int], None]

Backend = Literal["auto", "numpy", "numba"]

#: Backend name → module providing ``sample`` and ``advance`` (see
#: :mod:`uavform.engine.step_numpy`).
BACKENDS = {"numpy": "uavform.engine.step_numpy", "numba": "uavform.engine.numba.step"}


def _backend(name: str, params: BatchParams) -> ModuleType:
    if not params.plain and (name == "auto" or name in BACKENDS):
        # the compiled kernels implement plain SPEC §1 only: [controller] variants and
        # [disturbances] run on the reference path, whichever backend was asked for
        return importlib.import_module(BACKENDS["numpy"])
    if name == "auto":
        try:  # compiled whenever numba is there: a warm cache loads in well under a second
            return importlib.import_module(BACKENDS["numba"])
        except ImportError:  # numba not installed: the reference path gives the same numbers
            return importlib.import_module(BACKENDS["numpy"])
    if name not in BACKENDS:
        raise ValueError(f"`backend` must be one of auto, {', '.join(BACKENDS)} (got {name!r})")
    return importlib.import_module(BACKENDS[name])


@dataclass(frozen=True)
class Recording:
    """The recorded samples of a batch, time first.

    ``steps`` ``(S,)``: the sample indices ``k`` recorded. UAV arrays ``(S, B, N, 3)``, leader
    arrays ``(S, B, 3)``, ``mode`` (χ) and ``centre_error`` (m) ``(S, B)``. Units SI. ``every``
    is the recording stride; ``metrics`` holds the measures of every sample.
    ``disturbance`` holds what a disturbed batch records beside the true state (else ``None``).
    """

    steps: NDArray[np.int64]
    every: int
    position: Array
    velocity: Array
    command: Array
    offset: Array
    leader_position: Array
    leader_velocity: Array
    mode: NDArray[np.bool_]
    centre_error: Array
    metrics: MetricsAccumulator
    disturbance: Disturbed | None = None


def _recorded_steps(params: BatchParams, every: int, record: bool) -> NDArray[np.int64]:
    if not record:
        return np.zeros(0, dtype=np.int64)
    ks = np.arange(0, params.steps + 1, every, dtype=np.int64)
    return np.union1d(ks, params.steps_each)


def _norm(x: Array) -> Array:
    return np.asarray(np.linalg.norm(x, axis=-1))


def _measure(
    P: BatchParams, reducer: UavReducer, p: Array, v: Array, desired: Array, s: Sample
) -> SampleMeasures:
    """The per-sample reductions of one sample (``T = 1``) for the metrics."""
    tracking = tracking_term(p, v, desired, s.leader_velocity, P.kp, P.kv)
    close = np.zeros(P.batch, dtype=np.int64)
    near = np.flatnonzero(s.min_separation < P.d_col)  # pairs are counted only where any is close
    if near.size:
        close[near] = close_pairs(p[near], P.d_col[near], P.uav_mask[near])
    return reducer.reduce(
        _norm(s.command)[None],
        _norm(tracking)[None],
        _norm(v)[None],
        _norm(p - desired)[None],
        _norm(v - s.leader_velocity[:, None, :])[None],
        s.clearance[None],
        s.min_separation[None],
        close[None],
        s.mode[None],
    )


def run_batch(
    params: BatchParams,
    progress: Progress | None = None,
    *,
    every: int = 1,
    record: bool = True,
    backend: Backend = "numpy",
) -> Recording:
    """Run SPEC §1 for every member of ``params``, ``k = 0 … K_b``.

    Records the samples ``k`` with ``k % every == 0`` and each member's last sample ``K_b``
    (none when ``record`` is false); the measures always come from every sample. A batch
    with ``[disturbances]`` runs the numpy path of :mod:`uavform.disturbances.disturbed`, whatever
    ``backend`` says (the compiled kernels implement plain SPEC §1 only).
    """
    if every < 1:
        raise ValueError(f"`every` must be >= 1 (got {every})")
    step = _backend(backend, params)
    P = params
    K, B, N = P.steps, P.batch, P.count
    steps = _recorded_steps(P, every, record)
    slot = {int(k): i for i, k in enumerate(steps)}
    S = len(steps)
    dist = None if P.undisturbed else Disturbed(P, S)  # issue 8
    rec = Recording(
        steps=steps,
        every=every,
        position=np.empty((S, B, N, 3)),
        velocity=np.empty((S, B, N, 3)),
        command=np.empty((S, B, N, 3)),
        offset=np.empty((S, B, N, 3)),
        leader_position=np.empty((S, B, 3)),
        leader_velocity=np.empty((S, B, 3)),
        mode=np.empty((S, B), dtype=bool),
        centre_error=np.empty((S, B)),
        metrics=MetricsAccumulator(P.dt, P.steps_each, P.uav_mask),
        disturbance=dist,
    )
    if step.__name__ == BACKENDS["numba"]:  # the whole run in one compiled loop
        compiled = importlib.import_module("uavform.engine.numba.loop")
        fields = ("position", "velocity", "command", "offset", "leader_position",
                  "leader_velocity", "mode", "centre_error")  # fmt: skip
        slots = np.full(K + 1, -1, dtype=np.int64)
        slots[steps] = np.arange(S)
        metrics = compiled.run_compiled(P, slots, {f: getattr(rec, f) for f in fields}, progress)
        return dataclasses.replace(rec, metrics=metrics)
    p_l = P.start.copy()
    p = p_l[:, None, :] + offsets_to_world(P.v_shape, P.d_f, P.d_r, P.d_u)
    v = np.broadcast_to(P.v_ref[:, None, None] * P.d_f[:, None, :], (B, N, 3)).copy()
    o_prev = P.v_shape
    reducer = UavReducer(P.dt, P.uav_mask)
    hooks = None if P.controller_plain else VariantHooks(P)  # [controller] variants' state
    for k in range(K + 1):
        if dist is not None:  # issue 8 (with the [controller] variants, if any)
            s = dist.sample(k, p, v, p_l, o_prev, hooks)
        elif hooks is None:
            s = step.sample(P, p, v, p_l, o_prev)
        else:
            s = step.sample(P, p, v, p_l, o_prev, hooks)
        desired = p_l[:, None, :] + s.offset
        if dist is None:
            rec.metrics.update(k, _measure(P, reducer, p, v, desired, s))
        else:
            rec.metrics.update(k, dist.measures(reducer, p, v, desired, s))
        i = slot.get(k)
        if i is not None:
            rec.position[i], rec.velocity[i], rec.command[i], rec.offset[i] = (
                p, v, s.command, s.offset
            )  # fmt: skip
            rec.leader_position[i], rec.leader_velocity[i] = p_l, s.leader_velocity
            rec.mode[i], rec.centre_error[i] = s.mode, s.centre_error
            if dist is not None:
                dist.record(i)
        if k < K:
            if dist is None:
                p, v, p_l = step.advance(P, p, v, p_l, s)
            else:
                p, v, p_l = dist.advance(p, v, p_l, s)
        o_prev = s.offset_leader
        if progress is not None and (k % 250 == 0 or k == K):
            progress(k + 1, K + 1)
    return rec


def runs_from_recording(rec: Recording, scenarios: Sequence[Scenario]) -> list[Run]:
    """Split a batch recording into one :class:`Run` per scenario (contiguous copies)."""
    out = []
    for b, sc in enumerate(scenarios):
        kb, n = sc.steps, sc.formation.count
        take = np.flatnonzero(
            (rec.steps <= kb) & ((rec.steps % rec.every == 0) | (rec.steps == kb))
        )
        steps = rec.steps[take]

        def pick(a: NDArray[Any], uav: bool = False) -> NDArray[Any]:
            picked = a[take, b, :n] if uav else a[take, b]  # noqa: B023 - used at once
            return np.ascontiguousarray(picked)

        summary = rec.metrics.result(b)
        summary["duration"] = sc.simulation.duration
        dist = rec.disturbance if sc.disturbances is not None and sc.disturbances.active else None
        if dist is not None:
            summary.update(dist.metrics.result(b))
        out.append(
            Run(
                scenario=sc,
                t=steps.astype(np.float64) * sc.simulation.dt,
                position=pick(rec.position, True),
                velocity=pick(rec.velocity, True),
                command=pick(rec.command, True),
                offset=pick(rec.offset, True),
                leader_position=pick(rec.leader_position),
                leader_velocity=pick(rec.leader_velocity),
                mode=pick(rec.mode),
                centre_error=pick(rec.centre_error),
                step=steps,
                summary=summary,
                disturbance=None if dist is None else dist.rec.pick(take, b, n),
            )
        )
    return out


def simulate_batch(
    scenarios: Sequence[Scenario],
    progress: Progress | None = None,
    *,
    record_every: int = 1,
    metrics_only: bool = False,
    backend: Backend = "auto",
) -> list[Run]:
    """Simulate many scenarios in one vectorised pass along the batch axis.

    Members may differ in UAV count, obstacles, gains, offsets, heading, ``Δt`` and duration.
    ``record_every`` keeps every m-th sample (and the last); ``metrics_only`` keeps none —
    the measures (``Run.metrics()``) still come from every sample. ``backend``: ``"numpy"``
    (reference), ``"numba"`` (compiled: one whole-run loop, with neighbour grids and
    obstacle trees for members of more than 32 UAVs or obstacles) or ``"auto"`` (numba
    when installed, numpy otherwise). Batches with ``[controller]`` variants or
    ``[disturbances]`` take the numpy path whatever is asked: only it implements them.
    Returns one :class:`Run` per scenario, in order.
    """
    scenarios = list(scenarios)
    if not scenarios:
        return []
    rec = run_batch(
        BatchParams.from_scenarios(scenarios),
        progress,
        every=record_every,
        record=not metrics_only,
        backend=backend,
    )
    return runs_from_recording(rec, scenarios)


def simulate(
    scenario: Scenario,
    progress: Progress | None = None,
    *,
    record_every: int = 1,
    metrics_only: bool = False,
    backend: Backend = "auto",
) -> Run:
    """Simulate one scenario (a batch of one) and return its :class:`~uavform.results.run.Run`.

    ``progress``, when given, is called as ``progress(samples_done, samples_total)``; the
    other options are those of :func:`simulate_batch`.
    """
    return simulate_batch(
        [scenario], progress, record_every=record_every, metrics_only=metrics_only,
        backend=backend,
    )[0]  # fmt: skip
