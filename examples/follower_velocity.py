"""Which desired velocity should a follower track in a turn? A measured comparison.

A slot that turns with the leader frame moves at ``v_l + ω × o_i``: the outer wing faster than
the leader, the inner one slower. This script flies the paper's formation (its gains, its V,
25 m/s) round a circle of radius 150 m twice, once with each value of
``[control] follower_velocity`` — ``"slot"`` (the slot's rigid-body velocity) and ``"leader"``
(the leader's velocity, as in eq. 8) — and prints the tracking error in the steady turn (the
second half of the run), the effort and the separation. docs/model.md ("Routes") shows the
table it printed and the closed form of the steady error.

    python examples/follower_velocity.py [--radius 150] [--duration 60]
"""

from __future__ import annotations

import argparse

import numpy as np

import uavform


def circle(radius: float, laps: int, height: float = 20.0) -> list[list[float]]:
    """Waypoints of a circle of ``radius`` m about the origin, flown counter-clockwise from
    ``(0, −radius)``: the corners of a square of side ``2 radius``, whose arcs of radius
    ``radius`` make the circle exactly."""
    r = radius
    corners = [[r, -r], [r, r], [-r, r], [-r, -r]]
    return [[x, y, height] for x, y in [[0.0, -r], *corners * laps, [0.0, -r]]]


def main() -> None:
    """Fly both variants and print one line each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radius", type=float, default=150.0, help="circle radius, m")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time, s")
    args = parser.parse_args()
    base = uavform.load_scenario("paper", {
        "leader.route": circle(args.radius, 2), "leader.turn_radius": args.radius,
        "obstacles": [], "simulation.duration": args.duration,
    })  # fmt: skip
    print(f"circle r = {args.radius:g} m, v = {base.leader.speed_ref:g} m/s, "
          f"ω = {base.leader.speed_ref / args.radius:.3f} rad/s; steady = second half")  # fmt: skip
    for choice in ("slot", "leader"):
        run = uavform.simulate(base.with_overrides({"control.follower_velocity": choice}))
        m = run.metrics()
        half = len(run.t) // 2
        err = np.linalg.norm(run.position - run.desired_position, axis=-1)[half:].max(axis=0)
        print(
            f"{choice:7s} position error per UAV {np.round(err, 2).tolist()} m "
            f"(worst {err.max():.2f}); mean ‖u‖ {m['mean_control_accel']:.2f}, "
            f"peak {m['peak_control_accel']:.1f} m/s²; min separation "
            f"{m['min_separation']:.2f} m"
        )


if __name__ == "__main__":
    main()
