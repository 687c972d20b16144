"""The drawing geometry of :mod:`uavform.figures.outlines` against closed forms: footprints,
the outline of a wall's union of capsules, 3-D faces and rims, extents along axes and routes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavform.config.obstacles import (
    BoxObstacle,
    CylinderObstacle,
    SphereObstacle,
    WallObstacle,
)
from uavform.figures.outlines import (
    core_reach,
    footprint,
    horizontal_distance,
    outline_pieces,
    part_edges,
    part_faces,
    parts_extent,
    route_span,
)

BOX = BoxObstacle(shape="box", center=(10.0, -4.0, 6.0), size=(8.0, 3.0, 12.0), yaw=25.0)
CYL = CylinderObstacle(shape="cylinder", center=(2.0, 3.0, 5.0), radius=1.5, height=10.0)
L_WALL = WallObstacle(
    shape="wall", points=((0.0, 0.0), (20.0, 0.0), (20.0, 20.0)), thickness=2.0, bottom=0.0,
    top=8.0,
)  # fmt: skip


def _box_corners(shift: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """The box's four corners from its yaw, by hand: c + R(ψ) (±l_x/2, ±l_y/2)."""
    psi = math.radians(25.0)
    out = []
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        x, y = sx * 4.0, sy * 1.5
        out.append((10.0 + shift[0] + x * math.cos(psi) - y * math.sin(psi),
                    -4.0 + shift[1] + x * math.sin(psi) + y * math.cos(psi)))  # fmt: skip
    return np.array(out)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``(N, 2)`` to the segment ``a``–``b`` (the textbook projection)."""
    d = b - a
    s = np.clip(((p - a) @ d) / (d @ d), 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + s[:, None] * d), axis=1))


def test_a_box_footprint_is_its_four_rotated_corners() -> None:
    poly = footprint(BOX.parts()[0])
    assert poly == pytest.approx(_box_corners(), abs=1e-12)
    moved = footprint(BOX.parts()[0], shift=(3.0, -2.0, 7.0))
    assert moved == pytest.approx(_box_corners((3.0, -2.0)), abs=1e-12)
    x, y = poly[:, 0], poly[:, 1]  # counter-clockwise: positive shoelace area l_x · l_y
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    assert area == pytest.approx(8.0 * 3.0)


@pytest.mark.parametrize("ob", [CYL, SphereObstacle(center=(2.0, 3.0, 5.0), radius=1.5)])
def test_a_round_footprint_is_a_circle_of_the_radius(ob: object) -> None:
    poly = footprint(ob.parts()[0], grow=0.5, arc=6)  # type: ignore[attr-defined]
    assert len(poly) == 24  # 4 × 6 distinct points: the arcs' shared ends are dropped once
    assert np.hypot(poly[:, 0] - 2.0, poly[:, 1] - 3.0) == pytest.approx(np.full(24, 2.0))


def test_horizontal_distance_of_a_capsule_is_the_segment_distance_minus_half_the_thickness() -> (
    None
):
    part = L_WALL.parts()[0]
    rng = np.random.default_rng(3)
    pts = rng.uniform(-5.0, 25.0, size=(200, 2))
    expected = _segment_distance(pts, np.array([0.0, 0.0]), np.array([20.0, 0.0])) - 1.0
    assert horizontal_distance(pts, part) == pytest.approx(expected, abs=1e-12)


def test_the_outline_of_a_bent_wall_lies_on_its_union_and_has_the_closed_form_length() -> None:
    pieces = outline_pieces(L_WALL.parts())
    pts = np.vstack(pieces)
    a, b, c = np.array([0.0, 0.0]), np.array([20.0, 0.0]), np.array([20.0, 20.0])
    dist = np.minimum(_segment_distance(pts, a, b), _segment_distance(pts, b, c))
    assert dist == pytest.approx(np.full(len(pts), 1.0), abs=1e-6)  # on the boundary, r = 1
    # Perimeter of the union: both ends' half circles (π r each), the outer corner's quarter
    # circle (π r / 2), the outer sides (L, L) and the inner ones cut at the corner (L − r).
    big, r = 20.0, 1.0
    exact = 4 * big - 2 * r + 2.5 * math.pi * r
    length = sum(float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) for p in pieces)
    # 8 chords per quarter circle fall short of the arcs by the factor sin(θ/2)/(θ/2), θ = π/16
    chord = math.sin(math.pi / 32) / (math.pi / 32)
    # (where a side meets the next part tangentially, the 1e-9 m tolerance shortens it by
    # about √(2 · 1e-9 · 21) ≈ 2e-4 m)
    assert length == pytest.approx(4 * big - 2 * r + 2.5 * math.pi * r * chord, abs=1e-3)
    assert length < exact


def test_the_outline_grown_by_d_obs_is_d_obs_outside_the_surface() -> None:
    pts = np.vstack(outline_pieces(L_WALL.parts(), grow=5.0))
    a, b, c = np.array([0.0, 0.0]), np.array([20.0, 0.0]), np.array([20.0, 20.0])
    dist = np.minimum(_segment_distance(pts, a, b), _segment_distance(pts, b, c))
    assert dist == pytest.approx(np.full(len(pts), 6.0), abs=1e-6)


def test_a_single_part_outline_is_its_closed_footprint() -> None:
    (piece,) = outline_pieces(BOX.parts())
    assert piece[:-1] == pytest.approx(_box_corners()) and piece[-1] == pytest.approx(piece[0])


def test_box_faces_are_its_eight_corners_at_both_heights() -> None:
    faces = part_faces(BOX.parts()[0])
    assert len(faces) == 6
    corners = np.unique(np.vstack(faces).round(9), axis=0)
    expected = np.vstack([np.column_stack([_box_corners(), np.full(4, z)]) for z in (0.0, 12.0)])
    assert corners == pytest.approx(np.unique(expected.round(9), axis=0))
    for f in faces:  # every face is flat: its corners span a plane
        rel = f - f.mean(axis=0)
        assert np.linalg.svd(rel, compute_uv=False)[-1] == pytest.approx(0.0, abs=1e-9)
    rims_and_edges = part_edges(BOX.parts()[0])
    assert len(rims_and_edges) == 2 + 4  # two rims and the four vertical corners


def test_cylinder_and_sphere_faces_lie_on_their_surfaces() -> None:
    verts = np.vstack(part_faces(CYL.parts()[0], resolution=16, shift=(1.0, 0.0, 2.0)))
    radial = np.hypot(verts[:, 0] - 3.0, verts[:, 1] - 3.0)
    assert radial == pytest.approx(np.full(len(verts), 1.5))
    assert set(np.round(verts[:, 2], 9)) == {2.0, 12.0}
    assert len(part_edges(CYL.parts()[0])) == 2  # rounded: its rims only
    ball = SphereObstacle(center=(1.0, 2.0, 3.0), radius=4.0)
    verts = np.vstack(part_faces(ball.parts()[0], resolution=12))
    assert np.linalg.norm(verts - [1.0, 2.0, 3.0], axis=1) == pytest.approx(
        np.full(len(verts), 4.0)
    )
    assert part_edges(ball.parts()[0]) == []


def test_extents_along_the_axes_are_the_closed_form_half_widths() -> None:
    lo, hi = parts_extent(BOX.parts(), shift=(1.0, 2.0, 3.0))
    psi = math.radians(25.0)
    hx = 4.0 * math.cos(psi) + 1.5 * math.sin(psi)
    hy = 4.0 * math.sin(psi) + 1.5 * math.cos(psi)
    assert lo == pytest.approx([11.0 - hx, -2.0 - hy, 3.0])
    assert hi == pytest.approx([11.0 + hx, -2.0 + hy, 15.0])
    lo, hi = parts_extent(L_WALL.parts())
    assert lo == pytest.approx([-1.0, -1.0, 0.0]) and hi == pytest.approx([21.0, 21.0, 8.0])


def test_route_span_and_core_reach_of_a_wall_across_the_route() -> None:
    across = WallObstacle(
        shape="wall", points=((50.0, -10.0), (50.0, 10.0)), thickness=4.0, bottom=0.0, top=9.0
    )
    start, ahead = np.array([0.0, 0.0, 5.0]), np.array([1.0, 0.0, 0.0])
    assert route_span(across.parts(), start, ahead) == pytest.approx((48.0, 52.0))
    assert core_reach(across.parts(), start, ahead) == pytest.approx(50.0)
    slanted = np.array([math.cos(0.3), math.sin(0.3), 0.0])  # a box's core reaches further
    s_c = float(np.array([10.0, -4.0]) @ slanted[:2])
    u = np.array([math.cos(math.radians(25.0)), math.sin(math.radians(25.0))])
    core = 4.0 * abs(u @ slanted[:2]) + 1.5 * abs(u[0] * slanted[1] - u[1] * slanted[0])
    assert core_reach(BOX.parts(), np.zeros(3), slanted) == pytest.approx(s_c - core)
    assert route_span(BOX.parts(), np.zeros(3), slanted) == pytest.approx((s_c - core, s_c + core))
