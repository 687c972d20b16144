"""A second-order consensus formation controller with behaviour-based avoidance.

An example of a controller of your own, written only against uavform's public API
(``uavform``, ``uavform.controllers``): fly it with

    uavform run paper --controller examples/custom_controller.py:ConsensusController

or from Python with ``uavform.simulate(scenario, controller=ConsensusController())``.
docs/extending.md explains the contract; examples/compare_custom.py measures this controller
against the paper's.

The law. Each follower ``i`` steers its formation-shifted state ``(p_i − o_i, v_i)`` towards
that of its neighbours and of the virtual leader (second-order consensus with a reference):

    u_i = − Σ_m a_im [k_p ((p_i − o_i) − (p̂_m − o_m)) + k_v (v_i − v̂_m)]
          − b [k_p (p_i − p̂_l − o_i) + k_v (v_i − v̂_l)]
          + F_obs,i + F_sep,i

with ``o_i`` the reference's offset (world frame), ``p̂_m, v̂_m`` what UAV ``i`` holds of UAV
``m`` and ``p̂_l, v̂_l`` of the leader (``Observation`` views: exact, or noisy, delayed and
lossy under ``[disturbances]``), ``a_im = a`` for every active neighbour ``m ≠ i`` that UAV
``i`` sees within the communication radius ``r_c`` (else 0) and ``b`` the leader weight (every
follower hears the virtual leader). Unlike the paper's controller, whose tracking term pulls
each UAV towards its own slot only, consensus also couples each UAV to its neighbours' errors:
a UAV pushed out of its slot drags its neighbours with it, and the formation's shape is kept
relative to each other rather than to the leader alone. Offset rates ``ȯ_i`` (while the
formation changes shape) are not fed forward.

``F_obs`` and ``F_sep`` are Balch & Arkin's *avoid-static-obstacle* and *avoid-robot* motor
schemas, turned into accelerations: away from the obstacle's surface (the world's outward
normal) or from the other UAV, of magnitude 0 beyond the sphere of influence ``S``,
``G (S − d)/(S − M)`` between ``S`` and the safety margin ``M``, and the cap ``G_max`` (the
schemas' "infinite") within ``M``. These replace the paper's inverse-square APF terms.

The reference (the virtual leader's speed, the V / single-file switching and the smoothed
offsets) is the paper's, by composition: the controller holds a
:class:`~uavform.controllers.PaperController` and forwards ``reset`` and ``reference`` to it.
Composition rather than subclassing, because only the reference is reused: a subclass would
inherit the paper's ``command`` and its options (escape term, CBF flag), which this law does not
implement, and ``super()`` calls would tie it to the paper's internal state. With
``switching=False`` the reference is :class:`uavform.Controller`'s default (the V-shape at
``v_ref``, no switching), so the consensus law flies the passage in the V.

Sources:

- W. Ren, "Consensus strategies for cooperative control of vehicle formations", IET Control
  Theory & Applications 1(2), 2007 (formation by consensus on offset-shifted states).
- W. Ren and R. W. Beard, "Distributed Consensus in Multi-vehicle Cooperative Control",
  Springer, 2008 (second-order consensus with a reference state).
- T. Balch and R. C. Arkin, "Behavior-based formation control for multirobot teams", IEEE
  Transactions on Robotics and Automation 14(6), 1998 (the avoid-obstacle and avoid-robot
  schemas).

Shapes: batch ``B`` first, ``N`` UAVs, ``M`` obstacle slots; SI units throughout.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

import uavform
from uavform.controllers import (
    Command,
    FormationState,
    Observation,
    PaperController,
    Reference,
    Setup,
)

__all__ = ["ConsensusController", "consensus_term", "leader_term", "schema_magnitude"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def schema_magnitude(
    distance: Array, sphere: float, margin: float, gain: float, cap: float
) -> Array:
    """Balch & Arkin's avoid schema: 0 for ``d > S``, ``G (S − d)/(S − M)`` for
    ``M < d ≤ S``, ``G_max`` for ``d ≤ M``.

    ``distance`` ``d`` m, any shape; ``sphere`` ``S`` m > ``margin`` ``M`` m; ``gain`` ``G``
    and ``cap`` ``G_max`` m/s². Returns m/s², the shape of ``distance``.
    """
    ramp = gain * (sphere - distance) / (sphere - margin)
    return np.asarray(np.where(distance > sphere, 0.0, np.where(distance > margin, ramp, cap)))


def consensus_term(
    position: Array,
    velocity: Array,
    offset: Array,
    seen_position: Array,
    seen_velocity: Array,
    weight: Array,
    kp: float,
    kv: float,
) -> Array:
    """``−Σ_m a_im [k_p ((p_i − o_i) − (p̂_m − o_m)) + k_v (v_i − v̂_m)]``.

    ``position`` m, ``velocity`` m/s, ``offset`` ``o_i`` m (world frame): ``(B, N, 3)``;
    ``seen_position`` m, ``seen_velocity`` m/s ``(B, N, N, 3)``: ``[b, i, m]`` what UAV ``i``
    holds of UAV ``m``; ``weight`` ``a_im`` ``(B, N, N)`` (0 on the diagonal and for
    non-neighbours); ``kp`` 1/s², ``kv`` 1/s. Returns m/s², ``(B, N, 3)``.
    """
    shifted = position - offset
    seen_shifted = seen_position - offset[:, None, :, :]
    dp = shifted[:, :, None, :] - seen_shifted
    dv = velocity[:, :, None, :] - seen_velocity
    return np.asarray(-np.einsum("bnm,bnmi->bni", weight, kp * dp + kv * dv))


def leader_term(
    position: Array,
    velocity: Array,
    offset: Array,
    leader_position: Array,
    leader_velocity: Array,
    weight: float,
    kp: float,
    kv: float,
) -> Array:
    """``−b [k_p (p_i − p̂_l − o_i) + k_v (v_i − v̂_l)]``.

    ``position``, ``leader_position``, ``offset`` m and ``velocity``, ``leader_velocity``
    m/s: ``(B, N, 3)`` (the leader as each UAV holds it); ``weight`` ``b``; ``kp`` 1/s²,
    ``kv`` 1/s. Returns m/s², ``(B, N, 3)``.
    """
    dp = position - leader_position - offset
    dv = velocity - leader_velocity
    return np.asarray(-weight * (kp * dp + kv * dv))


def _unit(diff: Array, dist: Array, fallback: Array) -> Array:
    """``diff / dist`` over the last axis, ``fallback`` (broadcast) where ``dist = 0``."""
    zero = dist == 0.0
    unit = diff / np.where(zero, 1.0, dist)[..., None]
    return np.asarray(np.where(zero[..., None], fallback, unit))


class ConsensusController(uavform.Controller):
    """Second-order consensus with a virtual leader, plus Balch & Arkin avoidance (see the
    module docstring).

    Gains (the defaults fly every built-in scenario; all are per unit mass, so
    accelerations):

    - ``kp`` 1/s², ``kv`` 1/s: the consensus and leader gains ``k_p``, ``k_v``;
    - ``neighbour_weight`` ``a`` and ``leader_weight`` ``b``: dimensionless weights;
    - ``comm_radius`` ``r_c`` m: a UAV consults the UAVs it sees within it;
    - ``obstacle_sphere`` ``S`` m, ``obstacle_margin`` ``M`` m, ``obstacle_gain`` ``G`` m/s²:
      avoid-static-obstacle, on the signed distance to each surface;
    - ``separation_sphere`` m, ``separation_margin`` m, ``separation_gain`` m/s²:
      avoid-robot, on the distance between UAV centres;
    - ``cap`` ``G_max`` m/s²: each schema's magnitude inside its margin;
    - ``switching``: use the paper's reference (adaptive leader speed, V / single-file
      switching); ``False``: the V at ``v_ref`` throughout.

    Reports the diagnostics ``tracking`` (consensus + leader terms) and ``avoidance``
    (``F_obs + F_sep``), m/s² ``(B, N, 3)``, and ``neighbours`` ``(B, N)``, the number of UAVs
    each one consults.
    """

    name = "consensus"

    def __init__(
        self,
        *,
        kp: float = 2.0,
        kv: float = 3.0,
        neighbour_weight: float = 1.0,
        leader_weight: float = 1.0,
        comm_radius: float = 40.0,
        obstacle_sphere: float = 20.0,
        obstacle_margin: float = 1.5,
        obstacle_gain: float = 150.0,
        separation_sphere: float = 10.0,
        separation_margin: float = 3.0,
        separation_gain: float = 60.0,
        cap: float = 400.0,
        switching: bool = True,
    ) -> None:
        positive = {"kp": kp, "kv": kv, "comm_radius": comm_radius, "cap": cap}
        for key, value in positive.items():
            if not value > 0.0:
                raise ValueError(f"`{key}` must be > 0 (got {value})")
        for key, sphere, margin in (
            ("obstacle", obstacle_sphere, obstacle_margin),
            ("separation", separation_sphere, separation_margin),
        ):
            if not sphere > margin >= 0.0:
                raise ValueError(
                    f"`{key}_sphere` must exceed `{key}_margin` >= 0 (got {sphere}, {margin})"
                )
        self.kp, self.kv = kp, kv
        self.neighbour_weight, self.leader_weight = neighbour_weight, leader_weight
        self.comm_radius = comm_radius
        self.obstacle = (obstacle_sphere, obstacle_margin, obstacle_gain, cap)
        self.separation = (separation_sphere, separation_margin, separation_gain, cap)
        self.switching = switching
        self.paper = PaperController()

    def reset(self, setup: Setup) -> None:
        """Begin a batch; the paper's reference starts from ``O(−1) = O_V``."""
        super().reset(setup)
        self.paper.reset(setup)

    def reference(self, state: FormationState) -> Reference:
        """The paper's reference (eqs. 1–7), or the plain V at ``v_ref``."""
        if self.switching:
            return self.paper.reference(state)
        return super().reference(state)

    def command(self, obs: Observation, ref: Reference) -> Command:
        """``u_i`` m/s² ``(B, N, 3)`` from each UAV's view (see the module docstring)."""
        n = obs.position.shape[1]
        d_r = self.setup.frame[1]  # (B, 3): the left direction, for degenerate normals
        diff = obs.position[:, :, None, :] - obs.neighbour_position  # (B, N, N, 3), i from m
        dist = np.sqrt(np.einsum("bnmi,bnmi->bnm", diff, diff))
        others = obs.neighbour_mask
        # a failed UAV is no one to agree with (it is still one to avoid)
        linked = others & obs.active[:, None, :] & (dist <= self.comm_radius)
        weight = np.where(linked, self.neighbour_weight, 0.0)
        track = consensus_term(
            obs.position, obs.velocity, ref.offset, obs.neighbour_position,
            obs.neighbour_velocity, weight, self.kp, self.kv,
        ) + leader_term(
            obs.position, obs.velocity, ref.offset, obs.leader_position, obs.leader_velocity,
            self.leader_weight, self.kp, self.kv,
        )  # fmt: skip

        world = obs.world
        surface, normal = world.surface(obs.position, obs.t, d_r)  # (B, N, M), (B, N, M, 3)
        push = schema_magnitude(surface, *self.obstacle) * world.mask[:, None, :]
        f_obs = np.einsum("bnm,bnmi->bni", push, normal)

        # coincident UAVs: i < m pushed along +d_r, i > m along −d_r (as the paper does)
        side = np.where(np.triu(np.ones((n, n), dtype=bool), 1), 1.0, -1.0)
        away = _unit(diff, dist, side[None, :, :, None] * d_r[:, None, None, :])
        repel = np.where(others, schema_magnitude(dist, *self.separation), 0.0)
        f_sep = np.einsum("bnm,bnmi->bni", repel, away)

        avoid = f_obs + f_sep
        return Command(
            accel=np.asarray(track + avoid),
            diagnostics={
                "tracking": track,
                "avoidance": avoid,
                "neighbours": linked.sum(axis=2).astype(np.float64),
            },
        )
