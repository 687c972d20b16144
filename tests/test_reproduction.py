"""The paper's simulation study, reproduced by the calibrated ``paper`` scenario.

See docs/reproduction.md. Two kinds of test, on purpose kept apart:

* **targets** — one test per property the paper reports (Table 2, the mode history of Fig. 5,
  the settling of Figs. 6–8), each checked against the *paper's* number with the tolerance
  the calibration was asked to meet. They fail when the reproduction stops reproducing.
* **pins** — the calibrated run's own measures, to a relative 1e-6 (counts exactly, times to
  one sample). They fail when anything changes the study at all — a model change, an edit of
  the scenario — even while every target still holds, so that such a change is never silent.
  The tolerance is far above floating-point reordering (a perturbation of 1e-11 m in the start
  moves no measure by more than 2e-12 relative) and far below any real change.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import uavform
from uavform import Run

V_SEPARATION = 15.0 * math.sqrt(2.0)  # m, the initial V's closest pair
WINDOW_TOL = 1.0  # s
PAPER_WINDOWS = ((3.0, 6.0), (10.0, 12.0))  # s, Fig. 5


@pytest.fixture(scope="module")
def paper_run() -> Run:
    return uavform.simulate(uavform.load_scenario("paper"))


@pytest.fixture(scope="module")
def paper(paper_run: Run) -> dict[str, Any]:
    return paper_run.metrics()


# -- targets: the paper's numbers ----------------------------------------------------------------
def _within(value: float, paper: float, rel: float) -> bool:
    return abs(value - paper) <= rel * paper


TARGETS: list[Any] = [
    pytest.param(
        lambda m: len(m["single_file_windows"]) == 2, id="exactly-two-single-file-windows"
    ),
    *(
        pytest.param(
            lambda m, w=w, e=e, t=PAPER_WINDOWS[w][e]: (
                len(m["single_file_windows"]) > w
                and abs(m["single_file_windows"][w][e] - t) <= WINDOW_TOL
            ),
            id=f"window-{w + 1}-{'on' if e == 0 else 'off'}-near-{PAPER_WINDOWS[w][e]:g}s",
        )
        for w in (0, 1)
        for e in (0, 1)
    ),
    pytest.param(
        lambda m: abs(m["single_file_fraction"] - 0.15) <= 0.04, id="single-file-fraction-0.15"
    ),
    pytest.param(lambda m: abs(m["v_shape_fraction"] - 0.85) <= 0.04, id="v-shape-fraction-0.85"),
    pytest.param(
        lambda m: _within(m["mean_control_accel"], 5.478, 0.25), id="mean-control-accel-5.478"
    ),
    pytest.param(lambda m: _within(m["speed_min"], 16.642, 0.25), id="speed-min-16.642"),
    pytest.param(
        lambda m: 38.0 <= m["speed_max"] <= 40.0 * (1 + 1e-12), id="speed-max-at-the-40-bound"
    ),
    pytest.param(
        lambda m: m["initial_min_separation"] == pytest.approx(21.213, abs=5e-4),
        id="initial-min-separation-21.213",
    ),
    pytest.param(lambda m: 9.0 <= m["min_separation"] <= 12.0, id="min-separation-9-to-12"),
    pytest.param(lambda m: m["min_separation"] > 8.0, id="min-separation-above-d-col-8"),
    pytest.param(
        lambda m: 0.0 < m["min_obstacle_clearance"] <= 3.0, id="obstacle-clearance-0-to-3"
    ),
    pytest.param(lambda m: m["obstacle_contacts"] == 0, id="no-obstacle-contact"),
    pytest.param(
        lambda m: m["position_settle_time"] is not None and m["position_settle_time"] <= 16.0,
        id="position-error-below-1m-from-16s",
    ),
    pytest.param(
        lambda m: m["velocity_settle_time"] is not None and m["velocity_settle_time"] <= 20.0,
        id="velocity-error-below-1mps-from-20s",
    ),
    pytest.param(
        lambda m: abs(m["final_min_separation"] - V_SEPARATION) <= 1.0,
        id="final-separation-back-to-21.213",
    ),
]


@pytest.mark.parametrize("holds", TARGETS)
def test_paper_target(paper: dict[str, Any], holds: Callable[[dict[str, Any]], bool]) -> None:
    assert holds(paper), {k: paper[k] for k in sorted(paper)}


def test_v_shape_from_the_second_window_to_the_end(paper_run: Run, paper: dict[str, Any]) -> None:
    windows = paper["single_file_windows"]
    assert len(windows) == 2
    after = paper_run.t >= windows[1][1]
    assert after.any() and not paper_run.mode[after].any()
    # …and the offsets really are the V again at the end, not merely the flag.
    sc = paper_run.scenario
    np.testing.assert_allclose(
        paper_run.offset[-1], np.array(sc.formation.v_shape), atol=1e-9
    )  # d_f = +x, d_r = +y: the leader frame is the world frame here


def test_paper_keeps_table_1(paper_run: Run) -> None:
    """The calibration may not touch the values the paper states."""
    sc = paper_run.scenario
    assert sc.formation.count == 5 and sc.simulation.duration == 32.0
    assert (sc.control.speed_min, sc.leader.speed_ref, sc.control.speed_max) == (10, 25, 40)
    c = sc.control
    assert (c.kp, c.kv, c.k_obs, c.d_obs, c.k_col, c.d_col) == (5.0, 6.0, 2000, 25, 350, 8)
    assert sc.formation.smoothing == 0.1
    assert sc.formation.v_shape == (
        (0.0, 0.0, 0.0), (-15.0, 15.0, 0.0), (-15.0, -15.0, 0.0), (-30.0, 30.0, 0.0),
        (-30.0, -30.0, 0.0),
    )  # fmt: skip


def test_paper_reference_is_table_2_and_fig_5() -> None:
    ref = uavform.load_scenario("paper").reference
    assert ref is not None and ref.source == "Paper, Table 2 and Fig. 5"
    assert (ref.mean_control_accel, ref.speed_min, ref.speed_max) == (5.478, 16.642, 40.0)
    assert (ref.initial_min_separation, ref.min_obstacle_clearance) == (21.213, 1.36)
    assert ref.min_separation == 10.114
    assert (ref.v_shape_fraction, ref.single_file_fraction) == (0.85, 0.15)
    assert ref.single_file_windows == PAPER_WINDOWS


@pytest.mark.parametrize(
    ("name", "window"),
    [("narrow-passage", PAPER_WINDOWS[0]), ("separated-obstacles", PAPER_WINDOWS[1])],
    ids=["narrow-passage-causes-window-1", "separated-obstacles-cause-window-2"],
)
def test_each_environment_alone_gives_its_window(name: str, window: tuple[float, float]) -> None:
    """The two environments of the calibrated layout, alone, each switch exactly once."""
    paper = uavform.load_scenario("paper")
    sc = uavform.load_scenario(name)
    assert set(sc.obstacles) < set(paper.obstacles)
    assert sc.model_copy(update={"name": "paper", "obstacles": (), "description": ""}) == (
        paper.model_copy(update={"obstacles": (), "description": "", "reference": None})
    ), "the environments share every non-layout value with the paper scenario"
    m = uavform.simulate(sc).metrics()
    assert len(m["single_file_windows"]) == 1
    ((on, off),) = m["single_file_windows"]
    assert abs(on - window[0]) <= WINDOW_TOL and abs(off - window[1]) <= WINDOW_TOL
    assert m["obstacle_contacts"] == 0


# -- pins: the calibrated run itself ------------------------------------------------------------
#: From `uavform.simulate(uavform.load_scenario("paper")).metrics()` of the calibrated scenario.
PINNED_CONTINUOUS = {
    "mean_control_accel": 4.667249064549065,
    "peak_control_accel": 391.8071113834541,
    "speed_min": 16.8543904384917,
    "speed_max": 38.6313208151445,
    "initial_min_separation": 21.213203435596427,
    "min_separation": 11.552274790939498,
    "final_min_separation": 21.21320332883602,
    "min_obstacle_clearance": 1.5506234283351858,
    "max_position_error": 31.981065452428844,
    "max_velocity_error": 23.77524507953048,
}
PINNED_EXACT = {"obstacle_contacts": 0, "mode_switches": 4, "steps": 3200, "dt": 0.01}
PINNED_TIMES = {"position_settle_time": 15.63, "velocity_settle_time": 15.63}  # s
PINNED_WINDOWS = [[2.93, 6.06], [10.02, 11.99]]  # s
PINNED_SINGLE_FILE_SAMPLES = 510  # of K + 1 = 3201


@pytest.mark.parametrize("key", sorted(PINNED_CONTINUOUS))
def test_pinned_measure(paper: dict[str, Any], key: str) -> None:
    assert paper[key] == pytest.approx(PINNED_CONTINUOUS[key], rel=1e-6)


@pytest.mark.parametrize("key", sorted(PINNED_EXACT))
def test_pinned_count(paper: dict[str, Any], key: str) -> None:
    assert paper[key] == PINNED_EXACT[key]


@pytest.mark.parametrize("key", sorted(PINNED_TIMES))
def test_pinned_settle_time(paper: dict[str, Any], key: str) -> None:
    assert paper[key] == pytest.approx(PINNED_TIMES[key], abs=0.01 + 1e-9)


def test_pinned_windows(paper: dict[str, Any]) -> None:
    windows = paper["single_file_windows"]
    assert len(windows) == len(PINNED_WINDOWS)
    for got, pinned in zip(windows, PINNED_WINDOWS, strict=True):
        assert got == pytest.approx(pinned, abs=0.01 + 1e-9)  # one sample


def test_pinned_fractions(paper: dict[str, Any]) -> None:
    samples = PINNED_SINGLE_FILE_SAMPLES
    assert paper["single_file_fraction"] == pytest.approx(samples / 3201, abs=1.5 / 3201)
    assert paper["v_shape_fraction"] == pytest.approx(1 - samples / 3201, abs=1.5 / 3201)


def test_final_position_error_is_negligible(paper: dict[str, Any]) -> None:
    # Pinned absolutely: at 9e-8 m a relative pin would measure rounding, not the model.
    assert paper["final_position_error_max"] == pytest.approx(8.742658291428378e-08, abs=1e-9)
