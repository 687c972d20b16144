"""The forensics of one run (uavform.suite.forensics): every cause from a scenario built to fail
that way, its details checked against geometry and closed forms, not against earlier output.

Small scenarios on the numpy path (no compilation): 1–3 UAVs, a few seconds, Δt 0.01–0.02 s.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest

import uavform
from uavform import Run, Scenario
from uavform.controllers import Command, Observation, PaperController, Reference
from uavform.controllers.contract import FormationState
from uavform.results.accumulator import CHATTER_GAP
from uavform.suite.forensics import CAUSES, CRITERIA, Assessment, Limits, assess, course_progress
from uavform.vehicles.contract import Vehicle, VehicleStep

V_REF = 25.0  # m/s, the default leader.speed_ref
BACK = 15.0  # m, how far the default V's wing slots sit behind the leader


def _scenario(**sections: Any) -> Scenario:
    """A small scenario: the defaults (3 UAVs in the V, v_ref 25 m/s) with ``sections``."""
    data: dict[str, Any] = {"simulation": {"duration": 4.0, "dt": 0.01}, "formation": {"count": 3}}
    data.update(sections)
    return Scenario.model_validate(data)


def _run(sc: Scenario, **kw: Any) -> Run:
    return uavform.simulate(sc, backend="numpy", **kw)


def _only(a: Assessment, cause: str) -> None:
    """``a`` failed for ``cause`` alone, and exactly the criteria behind it failed."""
    assert a.causes == (cause,) and a.primary == cause and not a.success
    assert set(a.details) == set(a.severity) == {cause}


# -- success and the plain shortfall -------------------------------------------------------------
@pytest.fixture(scope="module")
def open_field() -> Run:
    return _run(uavform.load_scenario("open-field", {"simulation.duration": 4.0,
                                                     "formation.count": 3}))  # fmt: skip


def test_success_passes_every_criterion(open_field: Run) -> None:
    a = assess(open_field, Limits(goal=60.0))
    assert a.success and a.causes == () and a.primary is None
    assert list(a.passed) == list(CRITERIA) and all(a.passed.values())
    assert a.details == {} and a.severity == {}
    # the wings, 15 m behind the leader, are the last past the goal: (goal + 15) / v_ref
    assert a.time_to_pass == pytest.approx((60.0 + BACK) / V_REF, abs=0.011)


def test_late_when_the_goal_is_beyond_the_flight(open_field: Run) -> None:
    a = assess(open_field, Limits(goal=200.0))  # 4 s at 25 m/s is 100 m
    _only(a, "late")
    assert not a.passed["arrival"] and a.time_to_pass is None
    progress = V_REF * 4.0 - BACK  # the wings, in their slots at the end
    assert a.details["late"] == {"progress": pytest.approx(progress, abs=1e-9), "goal": 200.0}
    assert a.severity["late"] == pytest.approx(200.0 - progress, abs=1e-9)


# -- contact and separation ----------------------------------------------------------------------
RHO = 3.1  # m: the sphere on UAV 1's path
CONTACT = {
    "simulation": {"duration": 5.0, "dt": 0.02},
    "control": {"k_obs": 0.0},  # no repulsion: UAV 1 flies straight into it
    "obstacles": [
        {"center": [60.0, -60.0, 20.0], "radius": 2.0},  # a decoy far to the right
        {"center": [100.0, BACK, 20.0], "radius": RHO},  # on UAV 1's path (slot (-15, 15, 0))
    ],
}


@pytest.fixture(scope="module")
def contact_run() -> Run:
    return _run(_scenario(**CONTACT))


def test_contact_names_the_uav_the_obstacle_and_the_time(contact_run: Run) -> None:
    a = assess(contact_run, Limits(goal=50.0))
    _only(a, "contact")
    d = a.details["contact"]
    assert d["uav"] == 1 and d["obstacle"] == 1
    # UAV 1 starts at x = -15 at 25 m/s: it reaches the surface (x = 100 - ρ) at this time; the
    # first sample with clearance ≤ 0 is at most one Δt later
    arrival = (100.0 - RHO + BACK) / V_REF
    assert arrival <= d["t"] <= arrival + 0.02 + 1e-9
    # it passes the centre within half a step's 0.5 m: the deepest sample is that close to ρ
    assert RHO - 0.25 - 1e-9 <= d["depth"] <= RHO + 1e-9
    assert a.severity["contact"] == d["depth"]


def test_separation_and_contact_together_in_precedence() -> None:
    # wings 5 m apart (slots (-15, 12) and (-15, 7)) with k_col = 0: nothing keeps them apart
    v_shape = [[0.0, 0.0, 0.0], [-15.0, 12.0, 0.0], [-15.0, 7.0, 0.0]]
    close = {**CONTACT, "formation": {"count": 3, "v_shape": v_shape},
             "control": {"k_obs": 0.0, "k_col": 0.0}}  # fmt: skip
    close["obstacles"] = [CONTACT["obstacles"][0], {"center": [100.0, 12.0, 20.0], "radius": RHO}]
    a = assess(_run(_scenario(**close)), Limits(goal=50.0))
    assert a.causes == ("contact", "separation") and a.primary == "contact"
    assert not a.passed["no_contact"] and not a.passed["separation"]
    assert a.details["contact"]["uav"] == 1 and a.details["contact"]["obstacle"] == 1
    sep = a.details["separation"]
    assert sep["pair"] == [1, 2] and sep["t"] == 0.0  # 5 m < d_col = 8 m from the start
    assert sep["min_separation"] == pytest.approx(5.0, abs=1e-9)
    assert 0.0 <= sep["t_min"] <= 5.0
    assert a.severity["separation"] == pytest.approx(8.0 - 5.0, abs=1e-9)


# -- stall and deadlock ---------------------------------------------------------------------------
def test_stall_in_the_apf_local_minimum() -> None:
    # one UAV, a wide sphere centred on its path (neither side: no switch), strong APF, and
    # v_min = 0 so that it can park where repulsion cancels tracking
    sc = _scenario(
        simulation={"duration": 8.0, "dt": 0.02},
        formation={"count": 1, "v_shape": [[0.0, 0.0, 0.0]], "single_file": [[0.0, 0.0, 0.0]]},
        control={"speed_min": 0.0, "k_obs": 20000.0},
        obstacles=[{"center": [100.0, 0.0, 20.0], "radius": 30.0}],
    )
    run = _run(sc)
    a = assess(run, Limits(goal=150.0))
    assert a.primary == "stall" and "late" not in a.causes
    assert a.passed["no_contact"] and not a.passed["arrival"]
    d = a.details["stall"]
    assert d["uav"] == 0 and d["duration"] >= 0.5
    # it cannot stall before the repulsion starts (surface at 70 m, d_obs 25 m ahead: 1.8 s),
    # and once parked it stays: the stall lasts to the last sample
    assert d["t"] >= (70.0 - 25.0) / V_REF
    assert d["t"] + d["duration"] == pytest.approx(8.0 + 0.02, abs=1e-9)
    assert a.severity["stall"] == d["duration"]
    assert run.position[-1, 0, 0] < 70.0  # parked in front of the sphere
    assert "deadlock" in a.causes  # it is a stop as well


def test_deadlock_at_a_wall_across_the_route() -> None:
    # a wall across the route holds the whole V back (fixed-v: no file collapsing onto itself)
    wall = {"shape": "wall", "points": [[100.0, -300.0], [100.0, 300.0]], "thickness": 2.0,
            "bottom": 0.0, "top": 200.0}  # fmt: skip
    sc = _scenario(simulation={"duration": 8.0, "dt": 0.02}, control={"speed_min": 0.0},
                   controller={"switching": "fixed-v"}, obstacles=[wall])  # fmt: skip
    a = assess(_run(sc), Limits(goal=150.0))
    assert "deadlock" in a.causes and "late" not in a.causes and a.passed["no_contact"]
    d = a.details["deadlock"]
    assert d["goal"] == 150.0 and d["progress"] < 99.0  # short of the wall's face
    assert a.severity["deadlock"] == pytest.approx(150.0 - d["progress"])
    # free flight at 25 m/s until the front UAV is d_obs from the face (t = 74/25 s): a window
    # advancing < 5 m cannot start more than 0.2 s before that, nor end after the run
    assert 74.0 / V_REF - 0.2 < d["t"] <= 8.0 - 2.0


class HaltingLeader(PaperController):
    """The paper's controller whose virtual leader holds position from ``t_halt`` s on."""

    name = "halting"

    def __init__(self, t_halt: float) -> None:
        super().__init__()
        self.t_halt = t_halt

    def reference(self, state: FormationState) -> Reference:
        ref = super().reference(state)
        halt = (state.t >= self.t_halt - 1e-9)[:, None]
        return dataclasses.replace(ref, leader_velocity=np.where(halt, 0.0, ref.leader_velocity))


def test_deadlock_when_the_leader_stops() -> None:
    t_h, dt, window = 2.0, 0.02, 2.0
    sc = _scenario(simulation={"duration": 6.0, "dt": dt}, control={"speed_min": 0.0})
    a = assess(_run(sc, controller=HaltingLeader(t_h)), Limits(goal=100.0))
    _only(a, "deadlock")  # the UAVs sit in their slots: a stop, not a stall

    # after the halt each UAV's lead over its slot obeys y'' = -k_p y - k_v y', y(0) = 0,
    # y'(0) = v_ref; with k_p = 5, k_v = 6: y(τ) = v_ref/4 (e^-τ - e^-5τ)
    def y(tau: float) -> float:
        return V_REF / 4 * (math.exp(-tau) - math.exp(-5 * tau)) if tau > 0 else 0.0

    # a window [t, t + 2] before the halt advances v_ref (t_h - t) + y(t + 2 - t_h) m
    starts = np.arange(0.0, t_h, dt)
    advance = np.array([V_REF * (t_h - s) + y(s + window - t_h) for s in starts])
    expected = starts[np.flatnonzero(advance < 0.1 * V_REF * window)[0]]
    d = a.details["deadlock"]
    assert d["t"] == pytest.approx(expected, abs=2 * dt)  # Δt-discretised PD vs continuous
    assert d["progress"] == pytest.approx(V_REF * t_h - BACK + y(6.0 - t_h), abs=0.05)


# -- oscillation ----------------------------------------------------------------------------------
R_DET, SPHERES = 5.0, [50.1 + 10.0 * j for j in range(5)]  # m
CHATTER = {
    "leader": {"lambda_s": 0.0},  # the leader flies at v_ref whatever the UAVs do
    "detection": {"range": R_DET, "lateral": 30.0},
    "obstacles": [
        # the left side is valid all along (a wall beside the route, 29 m from it)...
        {
            "shape": "wall",
            "points": [[0.0, 30.0], [300.0, 30.0]],
            "thickness": 2.0,
            "top": 40.0,
            "bottom": 0.0,
        },
        # ... the right side only while one of these small spheres is within R_det ahead
        *({"center": [x, -30.0, 20.0], "radius": 1.0} for x in SPHERES),
    ],
}


def _expected_switches(dt: float, steps: int) -> tuple[int, int, float]:
    """From eq. 4: sphere j is valid while 0 < x_j - v_ref t ≤ R_det; χ = any of them valid
    (the wall holds the left side). Switch count, chattering count, first chattering time."""
    x = V_REF * dt * np.arange(steps + 1)
    mode = np.zeros(steps + 1, dtype=bool)
    for xj in SPHERES:
        mode |= (xj - x > 0) & (xj - x <= R_DET)
    k = np.flatnonzero(mode[1:] != mode[:-1]) + 1
    chatter = np.diff(k) * dt < CHATTER_GAP
    return len(k), int(chatter.sum()), float(k[1:][chatter][0] * dt)


@pytest.fixture(scope="module")
def chatter_run() -> Run:
    return _run(_scenario(**CHATTER))


def test_oscillation_from_a_chattering_window(chatter_run: Run) -> None:
    a = assess(chatter_run, Limits(goal=50.0))
    _only(a, "oscillation")
    switches, chatter, first = _expected_switches(0.01, 400)
    assert (switches, chatter) == (10, 9)  # five 0.2 s pulses, 0.2 s apart
    assert a.details["oscillation"] == {"chattering_switches": chatter,
                                        "mode_switches": switches,
                                        "t": pytest.approx(first, abs=1e-9)}  # fmt: skip
    assert a.severity["oscillation"] == chatter
    assert assess(chatter_run, Limits(goal=50.0, chatter_max=chatter)).success


# -- infeasible -----------------------------------------------------------------------------------
class Flagging(PaperController):
    """The paper's controller that calls its command infeasible at samples 100–149 and, for
    UAV 2 only (a per-UAV diagnostic), the CBF failed at samples 200–209."""

    name = "flagging"

    def command(self, obs: Observation, ref: Reference) -> Command:
        cmd = super().command(obs, ref)
        b, n = obs.position.shape[:2]
        failed = np.zeros((b, n), dtype=bool)
        failed[:, 2] = 200 <= obs.k < 210
        flags = {"infeasible": np.full(b, 100 <= obs.k < 150), "cbf_failed": failed}
        return Command(accel=cmd.accel, diagnostics={**cmd.diagnostics, **flags})


def test_infeasible_counts_the_flagged_samples() -> None:
    sc = _scenario(simulation={"duration": 3.0, "dt": 0.01})
    full = assess(_run(sc, controller=Flagging()), Limits(goal=30.0))
    _only(full, "infeasible")
    assert full.details["infeasible"] == {"samples": 50 + 10, "t": 1.0}
    assert full.severity["infeasible"] == 60.0
    sparse = assess(_run(sc, controller=Flagging(), record_every=5), Limits(goal=30.0))
    assert sparse.passed == full.passed  # every 5th sample: 100, 105, … 145 and 200, 205
    assert sparse.details["infeasible"] == {"samples": 10 + 2, "t": 1.0}


# -- speed ----------------------------------------------------------------------------------------
class Unbounded(Vehicle):
    """A double integrator with no speed bounds."""

    name = "unbounded"

    def step(self, p: Any, v: Any, u: Any, a_ext: Any, dt: Any) -> VehicleStep:
        a = u if a_ext is None else u + a_ext
        v_next = v + a * dt[:, None, None]
        return VehicleStep(position=p + v_next * dt[:, None, None], velocity=v_next, applied=a)


class Push(uavform.Controller):
    """Each UAV accelerates along the heading at its own constant rate, m/s²."""

    name = "push"

    def __init__(self, rates: list[float]) -> None:
        self.rates = np.array(rates)

    def command(self, obs: Observation, ref: Reference) -> Command:
        d_f = np.asarray(self.setup.frame[0])[:, None, :]
        return Command(accel=np.broadcast_to(self.rates[None, :, None] * d_f, obs.position.shape))


@pytest.mark.parametrize(
    ("rates", "uav", "bound", "final", "relative"),
    [
        # v_i(k) = 25 + a_i k Δt; v_max = 40, v_min = 10 m/s; 2 s
        ([10.0, -5.0, 30.0], 2, "max", 25.0 + 60.0, (85.0 - 40.0) / 40.0),
        ([-10.0, 0.0, 0.0], 0, "min", 25.0 - 20.0, (10.0 - 5.0) / 10.0),
    ],
    ids=["too-fast", "too-slow"],
)
def test_speed_outside_the_bounds(
    rates: list[float], uav: int, bound: str, final: float, relative: float
) -> None:
    sc = _scenario(simulation={"duration": 2.0, "dt": 0.01})
    a = assess(_run(sc, controller=Push(rates), vehicle=Unbounded()), Limits(goal=20.0))
    _only(a, "speed")
    d = a.details["speed"]
    assert (d["uav"], d["bound"], d["t"]) == (uav, bound, 2.0)  # the worst is the last sample
    assert d["speed"] == pytest.approx(final, abs=1e-9)
    # the first sample past the bound: 25 + a k Δt crosses 40 (or 10) at k = 15 / (a Δt)
    first = round(15.0 / (abs(rates[uav]) * 0.01)) + 1
    assert d["t_first"] == pytest.approx(first * 0.01, abs=1e-9)
    assert a.severity["speed"] == pytest.approx(relative, abs=1e-9)


# -- the course, failed UAVs, decimated recordings ------------------------------------------------
def test_progress_along_a_route() -> None:
    # an L: 100 m east, a 20 m turn, then north; the straight heading would stop counting at
    # x = 100, the route's arc length does not
    route = [[0.0, 0.0, 20.0], [100.0, 0.0, 20.0], [100.0, 150.0, 20.0]]
    sc = _scenario(simulation={"duration": 8.0, "dt": 0.02}, leader={"route": route})
    run = _run(sc)
    assert run.progress is not None
    along = course_progress(run)
    # UAV 0's slot is the leader's: its arc length is the leader's σ_l up to its distance from
    # the slot (its position error; the projection onto the path does not stretch it)
    error = np.linalg.norm(run.position[:, 0] - run.leader_position, axis=-1)
    assert np.all(np.abs(along[:, 0] - run.progress) <= error + 1e-9)
    assert along[-1, 0] > 150.0 > 100.0 + 20.0  # well past what the first leg's heading counts
    a = assess(run, Limits(goal=150.0))
    assert a.success and a.time_to_pass is not None
    # the wings' slots lie 15 m behind the leader on the last leg (the turn ends at σ ≈ 111 m):
    # they pass σ = 150 when the leader passes 165 m, plus their tracking lag out of the turn
    assert (150.0 + BACK) / V_REF <= a.time_to_pass <= (150.0 + BACK) / V_REF + 0.3


def test_a_removed_uav_is_not_waited_for() -> None:
    failure = {"failure": {"uav": 2, "time": 1.0, "mode": "remove"}}
    a = assess(_run(_scenario(disturbances=failure)), Limits(goal=60.0))
    assert a.success  # UAV 2 froze 10 m along (x = -15 + 25 m), the others flew on


@pytest.mark.parametrize("name", ["contact", "chatter"])
def test_decimated_recording_gives_the_same_verdict(name: str) -> None:
    sc = _scenario(**(CONTACT if name == "contact" else CHATTER))
    full, sparse = (assess(_run(sc, record_every=m), Limits(goal=50.0)) for m in (1, 5))
    assert sparse.passed == full.passed and sparse.causes == full.causes
    step = 5 * sc.simulation.dt
    for cause in full.causes:  # a recorded sample is at most 5 samples after the event
        t_full, t_sparse = full.details[cause]["t"], sparse.details[cause]["t"]
        assert t_full <= t_sparse <= t_full + step


# -- the record -----------------------------------------------------------------------------------
def test_json_round_trip(contact_run: Run, open_field: Run) -> None:
    for a in (assess(contact_run, Limits(goal=50.0)), assess(open_field, Limits(goal=60.0)),
              assess(open_field, Limits(goal=200.0))):  # fmt: skip
        d = a.to_json()
        text = json.dumps(d, allow_nan=False)
        assert json.loads(text) == d and d["success"] == a.success
        assert Assessment.from_json(json.loads(text)) == a


def test_causes_and_criteria_order() -> None:
    assert list(CRITERIA) == ["no_contact", "separation", "speed", "arrival", "steady", "feasible"]
    assert list(CAUSES) == ["contact", "separation", "infeasible", "stall", "deadlock",
                            "oscillation", "speed", "late"]  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"goal": math.inf}, "goal"),
        ({"goal": math.nan}, "goal"),
        ({"goal": 10.0, "deadlock_window": 0.0}, "deadlock_window"),
        ({"goal": 10.0, "deadlock_window": math.inf}, "deadlock_window"),
        ({"goal": 10.0, "deadlock_fraction": -0.1}, "deadlock_fraction"),
        ({"goal": 10.0, "chatter_max": -1}, "chatter_max"),
        ({"goal": 10.0, "chatter_max": 1.5}, "chatter_max"),
    ],
)
def test_limits_are_validated(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        Limits(**kwargs)


def test_a_uav_stuck_behind_a_wall_is_a_deadlock_of_that_uav() -> None:
    """The suite's passage family, level 2 (a gate half the V's width), first draw: the V
    re-forms before the rear UAVs are through, and they stay behind the wall while the rest
    fly on. The UAV named must end short of the wall's face, and the others past it."""
    from uavform.suite.definition import load_definition
    from uavform.suite.forensics import course_progress
    from uavform.suite.plan import level_scenarios

    definition = load_definition()
    family = definition.families["passage"]
    (_, sc), *_ = level_scenarios(family, 2, 1)
    run = uavform.simulate(sc)
    a = assess(run, Limits(goal=family.goal))
    assert "deadlock" in a.causes
    uav = a.details["deadlock"]["uav"]
    assert uav is not None
    face = min(min(p[0] for p in o.points) for o in sc.obstacles) - sc.obstacles[0].thickness / 2
    final = course_progress(run)[-1]
    assert final[uav] < face
    assert (final >= family.goal).sum() >= 1


def test_a_uav_on_a_delayed_view_is_no_stall() -> None:
    """Under a 0.5 s link delay (the robustness family's delay level 3) the commands look
    balanced against the true state's tracking term, but the controller's own stall measure,
    from what it saw, counts none: no stall is labelled, whatever else failed."""
    from uavform.suite.definition import load_definition
    from uavform.suite.plan import level_scenarios

    family = load_definition().families["robustness"]
    level = next(
        i
        for i, lv in enumerate(family.levels)
        if lv.difficulty["kind"] == "delay" and lv.difficulty["value"] == 0.5
    )
    (_, sc), *_ = level_scenarios(family, level, 1)
    run = uavform.simulate(sc, backend="numpy")
    a = assess(run, Limits(goal=family.goal))
    assert run.metrics()["stalls"] == 0
    assert "stall" not in a.causes
    assert not a.success
