"""Sphere obstacles: the paper's world, and the reference implementation of :class:`World`.

Contract: :class:`Spheres` holds centres ``c_j`` and radii ``ρ_j`` for ``B`` members, padded
to ``M`` slots (``mask``). Signed distance ``d_ij = ‖p_i − c_j‖ − ρ_j`` with outward normal
``(p_i − c_j)/‖p_i − c_j‖`` (eqs. 9–10; the fallback direction at the centre), and the
detection window of eq. 4 (docs/model.md, "Every sample, in this order", step 1). The
spheres are fixed: ``t`` is accepted and not used.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from uavform.config.batch import BatchParams
from uavform.config.obstacles import SphereObstacle
from uavform.config.scenario import Scenario
from uavform.model.route_detection import route_sides
from uavform.model.routes import Course
from uavform.world.contract import Frame, World

__all__ = ["Spheres"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


class Spheres(World):
    """Spheres: ``centers`` m ``(B, M, 3)``, ``radii`` m ``(B, M)``, ``mask`` ``(B, M)``
    (padding slots carry radius 0)."""

    def __init__(self, centers: Array, radii: Array, mask: Mask) -> None:
        self.centers = centers
        self.radii = radii
        self._mask = mask

    @classmethod
    def from_params(cls, params: BatchParams) -> Spheres:
        """The obstacles of a batch of scenarios."""
        return cls(params.centers, params.radii, params.mask)

    @classmethod
    def of_scenario(cls, scenario: Scenario) -> Spheres:
        """One scenario's spheres, unbatched: ``centers`` ``(M, 3)``, ``radii`` ``(M,)`` m
        (for the measures and figures of a single run; :meth:`distances` takes them). Raises
        ``ValueError`` when an obstacle is not a sphere."""
        obs = [o for o in scenario.obstacles if isinstance(o, SphereObstacle)]
        if len(obs) != len(scenario.obstacles):
            raise ValueError("Spheres.of_scenario: every obstacle must be a sphere")
        centers = np.array([o.center for o in obs], dtype=np.float64).reshape(-1, 3)
        radii = np.array([o.radius for o in obs], dtype=np.float64)
        return cls(centers, radii, np.ones(len(obs), dtype=bool))

    @property
    def mask(self) -> Mask:
        """``(B, M)``: which slots hold a real sphere."""
        return self._mask

    def surface(self, points: Array, t: Array, fallback: Array) -> tuple[Array, Array]:
        """``d_ij`` m ``(B, N, M)`` and ``n_ij`` ``(B, N, M, 3)``; ``fallback`` where
        ``p_i = c_j``. Shapes as in :meth:`World.surface`."""
        diff = points[:, :, None, :] - self.centers[:, None, :, :]
        dist = np.sqrt(np.einsum("bnmi,bnmi->bnm", diff, diff))
        at_centre = dist == 0.0
        normal = diff / np.where(at_centre, 1.0, dist)[..., None]
        normal = np.where(at_centre[..., None], fallback[:, None, None, :], normal)
        return dist - self.radii[:, None, :], normal

    def distances(self, points: Array) -> Array:
        """``d_ij = ‖p_i − c_j‖ − ρ_j`` m for points ``(…, N, 3)`` of members ``(…)``
        → ``(…, N, M)`` (the measuring path: the norm of numpy's ``linalg``)."""
        diff = points[..., :, None, :] - self.centers[..., None, :, :]
        return np.asarray(np.linalg.norm(diff, axis=-1) - self.radii[..., None, :])

    def clearance(self, points: Array, t: Array) -> Array:
        """``min_j d_ij`` m ``(B, N)``, ``+inf`` without obstacles."""
        if not self.slots:
            return np.full(points.shape[:2], np.inf)
        d = self.distances(points)
        return np.asarray(np.where(self.mask[:, None, :], d, np.inf).min(axis=-1))

    def detection(
        self, leader: Array, t: Array, frame: Frame, reach: Array, lateral: Array
    ) -> tuple[Mask, Mask]:
        """Eq. 4: valid when ``0 < s_j ≤ R_det``, ``|q_j| − ρ_j ≤ W_det`` and
        ``|h_j| < ρ_j``, on the left when ``q_j > 0`` and on the right when ``q_j < 0``;
        returns ``left``, ``right`` ``(B, M)``."""
        d_f, d_r, d_u = frame
        r = self.centers - leader[:, None, :]
        s = np.einsum("bmi,bi->bm", r, d_f)
        q = np.einsum("bmi,bi->bm", r, d_r)
        h = np.einsum("bmi,bi->bm", r, d_u)
        valid = (
            (s > 0.0)
            & (s <= reach[:, None])
            & (np.abs(q) - self.radii <= lateral[:, None])
            & (np.abs(h) < self.radii)
        )
        return np.asarray(valid & (q > 0.0)), np.asarray(valid & (q < 0.0))

    def route_detection(
        self, leader: Array, t: Array, course: Course, reach: Array, lateral: Array
    ) -> tuple[Mask, Mask]:
        """Eq. 4 along the routes of the members that fly one (``s_j``, ``q_j`` the centre's
        arc length ahead and offset from the path, ``h_j`` its height above the path there,
        :func:`~uavform.model.route_detection.route_sides`); ``left``, ``right`` ``(B, M)``."""
        left, right = self.detection(leader, t, course.frame, reach, lateral)
        routes = course.routes
        if routes is None or not self.slots:
            return left, right
        half = np.zeros((*self.radii.shape, 3))
        half[..., 2] = self.radii
        axis = np.zeros((*self.radii.shape, 2))
        axis[..., 0] = 1.0
        parts = (self.centers, self.radii, half, axis)
        on_left, on_right = route_sides(routes, course.progress, parts, reach, lateral, True)
        on, real = routes.on[:, None], self.mask
        return np.where(on, on_left & real, left), np.where(on, on_right & real, right)

    def behind(self, points: Array, t: Array, direction: Array, margin: Array) -> Mask:
        """``(p_i − c_j)·direction ≤ ρ_j + margin``, ``(B, N, M)``."""
        along = np.einsum(
            "bnmi,bi->bnm", points[:, :, None, :] - self.centers[:, None, :, :], direction
        )
        return np.asarray(along <= (self.radii + margin[:, None])[:, None, :])
