"""Control-barrier-function quadratic-program safety filter (CBF-QP) on the tracking command.

Contract: :func:`cbf_filter` takes the state of a batch and a nominal command ``u_nom``
``(B, N, 3)`` m/s² and returns the filtered command, solving for each member whose ``cbf``
option is on one QP over all its UAVs jointly:

    minimise ‖u − u_nom‖²  subject to  ḧ + k1 ḣ + k0 h ≥ 0  for every barrier h in range,

for the double integrator ``ṗ_i = v_i``, ``v̇_i = u_i`` (second-order, exponential CBFs:
Nguyen & Sreenath 2016; the Robotarium's barrier certificates, Wang, Ames & Egerstedt 2017,
for single integrators). Barriers: obstacles ``h = ‖p_i − c_j‖² − (ρ_j + δ)²`` and pairs
``h = ‖p_i − p_m‖² − d_s²`` (both UAVs of a pair in the same QP). Only obstacles whose
surface, and UAVs whose distance, is within ``cbf_range`` enter. When ``u_nom`` already
satisfies every constraint it is the QP's solution and is returned without calling the solver.
Constraints are written out in docs/model.md. Solver: OSQP (Stellato et al. 2020).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams

__all__ = ["CbfStats", "barrier_rows", "cbf_filter"]

Array = NDArray[np.float64]

#: Slack (m²/s²) by which a constraint may be violated and still count as met; OSQP's
#: tolerances are set well below it.
_TOL = 1e-6


@dataclass
class CbfStats:
    """Counters over a run, per member ``(B,)``: QPs solved and QPs the solver could not
    solve (the nominal command was then used)."""

    solved: NDArray[np.int64]
    failed: NDArray[np.int64]


def barrier_rows(
    p: Array,
    v: Array,
    centers: Array,
    radii: Array,
    margin: float,
    pair_distance: float,
    k1: float,
    k0: float,
    reach: float,
) -> tuple[Array, Array]:
    """The linear constraints ``A u ≥ b`` of one member, ``u`` stacked ``(3N,)``.

    ``p`` m, ``v`` m/s: ``(N, 3)`` real UAVs only; ``centers`` m ``(M, 3)``, ``radii`` m
    ``(M,)`` real obstacles only; ``margin`` δ m, ``pair_distance`` d_s m, ``k1`` 1/s,
    ``k0`` 1/s², ``reach`` (sensing radius) m. Obstacle row (``d = p_i − c_j``):
    ``2 d·u_i ≥ −2‖v_i‖² − 2 k1 d·v_i − k0 (‖d‖² − (ρ_j + δ)²)``; pair row
    (``d = p_i − p_m``, ``w = v_i − v_m``):
    ``2 d·(u_i − u_m) ≥ −2‖w‖² − 2 k1 d·w − k0 (‖d‖² − d_s²)``. Returns ``A`` ``(C, 3N)``
    and ``b`` ``(C,)`` m²/s⁴.
    """
    n = p.shape[0]
    rows: list[Array] = []
    rhs: list[Array] = []
    if centers.shape[0]:
        d = p[:, None, :] - centers[None, :, :]  # (N, M, 3)
        dist2 = np.einsum("nmi,nmi->nm", d, d)
        near = np.sqrt(dist2) - radii[None, :] <= reach
        i_idx, j_idx = np.nonzero(near)
        if i_idx.size:
            dd = d[i_idx, j_idx]
            a = np.zeros((i_idx.size, 3 * n))
            for ax in range(3):
                a[np.arange(i_idx.size), 3 * i_idx + ax] = 2.0 * dd[:, ax]
            vi = v[i_idx]
            h = dist2[i_idx, j_idx] - (radii[j_idx] + margin) ** 2
            rows.append(a)
            rhs.append(
                -2.0 * np.einsum("ci,ci->c", vi, vi) - 2.0 * k1 * np.einsum("ci,ci->c", dd, vi)
                - k0 * h
            )  # fmt: skip
    if n > 1:
        iu, im = np.triu_indices(n, k=1)
        d = p[iu] - p[im]
        dist2 = np.einsum("ci,ci->c", d, d)
        near = np.sqrt(dist2) <= reach
        iu, im, d, dist2 = iu[near], im[near], d[near], dist2[near]
        if iu.size:
            w = v[iu] - v[im]
            a = np.zeros((iu.size, 3 * n))
            for ax in range(3):
                a[np.arange(iu.size), 3 * iu + ax] = 2.0 * d[:, ax]
                a[np.arange(iu.size), 3 * im + ax] = -2.0 * d[:, ax]
            rows.append(a)
            rhs.append(
                -2.0 * np.einsum("ci,ci->c", w, w) - 2.0 * k1 * np.einsum("ci,ci->c", d, w)
                - k0 * (dist2 - pair_distance**2)
            )  # fmt: skip
    if not rows:
        return np.zeros((0, 3 * n)), np.zeros(0)
    return np.concatenate(rows), np.concatenate(rhs)


def _solve(u_nom: Array, a: Array, b: Array) -> Array | None:
    """``argmin ‖u − u_nom‖² s.t. a u ≥ b`` with OSQP; ``None`` when it is not solved."""
    import osqp  # optional dependency (extra "cbf"): imported only when the filter is on
    import scipy.sparse as sp

    m = u_nom.size
    prob = osqp.OSQP()
    prob.setup(
        sp.identity(m, format="csc"),
        -u_nom,
        sp.csc_matrix(a),
        b,
        np.full(b.shape, np.inf),
        verbose=False,
        eps_abs=1e-9,
        eps_rel=1e-9,
        polishing=True,
        max_iter=20000,
    )
    res = prob.solve(raise_error=False)
    if res.info.status not in ("solved", "solved inaccurate") or res.x is None:
        return None
    return np.asarray(res.x, dtype=np.float64)


def cbf_filter(P: BatchParams, p: Array, v: Array, u_nom: Array, stats: CbfStats) -> Array:
    """The CBF-QP filtered command of every member with ``cbf`` on (others unchanged).

    ``p`` m, ``v`` m/s, ``u_nom`` m/s²: ``(B, N, 3)``; ``stats`` is updated in place.
    Returns m/s², ``(B, N, 3)``.
    """
    V = P.variant
    assert V is not None
    out = u_nom.copy()
    for b in np.flatnonzero(V.cbf):
        real = P.uav_mask[b]
        obs = P.mask[b]
        a, rhs = barrier_rows(
            p[b, real], v[b, real], P.centers[b, obs], P.radii[b, obs],
            float(V.cbf_margin[b]), float(V.cbf_pair_distance[b]), float(V.cbf_k1[b]),
            float(V.cbf_k0[b]), float(V.cbf_range[b]),
        )  # fmt: skip
        nominal = u_nom[b, real].reshape(-1)
        if not rhs.size or (a @ nominal >= rhs - _TOL).all():
            continue
        x = _solve(nominal, a, rhs)
        if x is None:
            stats.failed[b] += 1
            continue
        stats.solved[b] += 1
        out[b, real] = x.reshape(-1, 3)
    return out
