"""Which leader speed and obstacle influence distance make the paper's controller flyable on an
airframe: a grid on the thrust-limited model (the second table of docs/vehicles.md).

    python examples/vehicle_tuning.py                          # px4-quadx and crazyflie
    python examples/vehicle_tuning.py --params hummingbird     # one airframe
    python examples/vehicle_tuning.py --limits                 # what the airframe would need

For each scenario, airframe, leader speed ``leader.speed_ref`` (m/s) and APF influence distance
``control.d_obs`` (m), one run of the thrust-limited model: the UAV-samples in contact with an
obstacle, the smallest clearance and the closest pair. The whole grid is one batch
(``simulate_batch``), so it runs compiled. A setting is *flyable* when it has no contact and
keeps every pair apart by more than ``d_col``. ``--limits`` instead flies ``paper`` on an
idealised airframe (``thrust_max`` 200 m/s², ``tilt_max`` 85°) over a grid of ``accel_limit``
(m/s²) and ``tau_attitude`` (s): how much acceleration and how fast an attitude the paper's
avoidance needs.
"""

from __future__ import annotations

import argparse
import itertools

import uavform

SCENARIOS = ("paper", "narrow-passage", "walled-corridor")
SPEEDS = (25.0, 20.0, 15.0, 12.0)  # m/s; the speed bounds stay [10, 40] m/s
REACH = (25.0, 40.0, 60.0)  # m, d_obs (the paper's is 25 m)
LIMITS = (14.0, 30.0, 60.0, 120.0)  # m/s², accel_limit (px4-quadx: 13.9)
LAGS = (0.184, 0.05, 0.0)  # s, tau_attitude (px4-quadx: 0.184)


def limits_table() -> None:
    """Print the ``--limits`` table (see the module docstring)."""
    grid = list(itertools.product(LIMITS, LAGS))
    over = {"vehicle.model": "thrust-limited", "vehicle.thrust_max": 200.0,
            "vehicle.tilt_max": 85.0}  # fmt: skip
    scenarios = [
        uavform.load_scenario(
            "paper", {**over, "vehicle.accel_limit": a, "vehicle.tau_attitude": tau}
        )
        for a, tau in grid
    ]
    runs = uavform.simulate_batch(scenarios, metrics_only=True)
    print("\npaper, thrust-limited, thrust_max 200 m/s², tilt_max 85°: contact UAV-samples / "
          "min clearance (m); **no contact** in bold\n")  # fmt: skip
    print("| accel_limit (m/s²) | " + " | ".join(f"tau_attitude = {t:g} s" for t in LAGS) + " |")
    print("|---|" + "---|" * len(LAGS))
    for a in LIMITS:
        cells = []
        for tau in LAGS:
            m = runs[grid.index((a, tau))].metrics()
            cell = f"{m['obstacle_contacts']} / {m['min_obstacle_clearance']:.2f}"
            cells.append(f"**{cell}**" if m["obstacle_contacts"] == 0 else cell)
        print(f"| {a:g} | " + " | ".join(cells) + " |")


def main() -> None:
    """Print one Markdown table per airframe (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--params", action="append", help="airframe (default: px4-quadx, crazyflie)"
    )
    parser.add_argument("--limits", action="store_true", help="the idealised-airframe grid")
    args = parser.parse_args()
    if args.limits:
        limits_table()
        return
    for frame in args.params or ["px4-quadx", "crazyflie"]:
        grid = list(itertools.product(SCENARIOS, SPEEDS, REACH))
        over = {"vehicle.model": "thrust-limited", "vehicle.params": frame}
        scenarios = [
            uavform.load_scenario(name, {**over, "leader.speed_ref": v, "control.d_obs": r})
            for name, v, r in grid
        ]
        runs = uavform.simulate_batch(scenarios, metrics_only=True)
        print(f"\n{frame} (thrust-limited): contact UAV-samples / min clearance (m) / "
              "min separation (m); **flyable** in bold\n")  # fmt: skip
        print("| scenario | v_ref (m/s) | " + " | ".join(f"d_obs = {r:g} m" for r in REACH) + " |")
        print("|---|---|" + "---|" * len(REACH))
        for name, speed in itertools.product(SCENARIOS, SPEEDS):
            cells = []
            for reach in REACH:
                i = grid.index((name, speed, reach))
                m, d_col = runs[i].metrics(), scenarios[i].control.d_col
                cell = (f"{m['obstacle_contacts']} / {m['min_obstacle_clearance']:.2f} / "
                        f"{m['min_separation']:.2f}")  # fmt: skip
                ok = m["obstacle_contacts"] == 0 and m["min_separation"] > d_col
                cells.append(f"**{cell}**" if ok else cell)
            print(f"| {name} | {speed:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
