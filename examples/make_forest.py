"""Print a seeded random forest of spherical obstacles as scenario TOML.

This is how the built-in ``swarm`` scenario's forest was made::

    python examples/make_forest.py --count 240 --seed 11 > forest.toml

Obstacles are kept apart (surface gap at least ``--gap``) and never placed behind
``--x-min``, so no UAV of a block formation that starts at the origin begins inside one.
"""

from __future__ import annotations

import argparse

import numpy as np


def forest(
    count: int,
    seed: int,
    x: tuple[float, float],
    y: tuple[float, float],
    radius: tuple[float, float],
    height: float,
    gap: float,
) -> list[tuple[float, float, float, float]]:
    """``count`` non-overlapping spheres ``(cx, cy, cz, r)`` in m, drawn with a seeded RNG."""
    rng = np.random.default_rng(seed)
    placed: list[tuple[float, float, float, float]] = []
    tries = 0
    while len(placed) < count:
        tries += 1
        if tries > 200 * count:
            raise SystemExit(f"could only place {len(placed)} of {count} obstacles")
        cx, cy = rng.uniform(*x), rng.uniform(*y)
        r = rng.uniform(*radius)
        if all(np.hypot(cx - px, cy - py) >= r + pr + gap for px, py, _, pr in placed):
            placed.append((round(cx, 2), round(cy, 2), height, round(r, 2)))
    return placed


def main() -> None:
    """Parse the command line and print the obstacles."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--count", type=int, default=240)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--x-min", type=float, default=150.0, help="m, forward start of the forest")
    ap.add_argument("--x-max", type=float, default=1400.0, help="m")
    ap.add_argument("--half-width", type=float, default=700.0, help="m, lateral half-width")
    ap.add_argument("--radius", type=float, nargs=2, default=(4.0, 12.0), help="m, min max")
    ap.add_argument("--height", type=float, default=20.0, help="m, centre height")
    ap.add_argument("--gap", type=float, default=25.0, help="m, least surface gap")
    a = ap.parse_args()
    trees = forest(
        a.count, a.seed, (a.x_min, a.x_max), (-a.half_width, a.half_width),
        tuple(a.radius), a.height, a.gap,
    )  # fmt: skip
    for cx, cy, cz, r in trees:
        print(f"[[obstacles]]\ncenter = [{cx}, {cy}, {cz}]\nradius = {r}\n")


if __name__ == "__main__":
    main()
