"""simulate_batch over varied members equals simulate of each; recording options keep metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import uavform
from uavform import Run, Scenario
from uavform.engine.loop import simulate, simulate_batch
from uavform.output.folder import write_run_folder
from uavform.results.metrics import compute_metrics

ARRAYS = ("t", "step", "position", "velocity", "command", "offset", "leader_position",
          "leader_velocity", "mode", "centre_error")  # fmt: skip


def _varied() -> list[Scenario]:
    """Members that differ in count, obstacles, gains, offsets, heading, dt and duration."""
    three = {
        "formation.count": 3,
        "formation.v_shape": [[0.0, 0.0, 0.0], [-12.0, 12.0, 0.0], [-12.0, -12.0, 0.0]],
        "formation.single_file": [[0.0, 0.0, 0.0], [-12.0, 0.0, 0.0], [-24.0, 0.0, 0.0]],
    }
    return [
        uavform.load_scenario("paper", {"simulation.duration": 12.0}),
        uavform.load_scenario("narrow-passage", {"control.kp": 7.0, "simulation.duration": 9.0}),
        uavform.load_scenario("open-field", {"leader.heading": [1.0, 1.0, 0.0], **three}),
        uavform.load_scenario(
            "separated-obstacles", {"simulation.dt": 0.02, "simulation.duration": 15.0}
        ),
        uavform.load_scenario("paper", {"simulation.duration": 6.0, "formation.smoothing": 1.0}),
        uavform.load_scenario(
            "open-field",
            {
                "formation.count": 1,
                "formation.v_shape": [[0.0, 0.0, 0.0]],
                "formation.single_file": [[0.0, 0.0, 0.0]],
                "simulation.duration": 3.0,
            },
        ),
    ]


def _close(a: Run, b: Run, rtol: float = 1e-12) -> None:
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        if x.dtype.kind == "f":
            scale = max(1.0, float(np.abs(y).max()))
            np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * scale, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)


@pytest.fixture(scope="module")
def alone() -> list[Run]:
    return [simulate(sc, backend="numpy") for sc in _varied()]


def test_batch_members_equal_their_single_runs_sample_by_sample(alone: list[Run]) -> None:
    batch = simulate_batch(_varied(), backend="numpy")
    assert [r.scenario for r in batch] == _varied()
    for got, want in zip(batch, alone, strict=True):
        _close(got, want)


def test_on_the_fly_metrics_equal_metrics_of_the_recording(alone: list[Run]) -> None:
    for run in alone:
        live, recorded = run.metrics(), compute_metrics(run)
        assert live.keys() == recorded.keys()
        for key, want in recorded.items():
            got = live[key]
            if isinstance(want, float):
                assert got == pytest.approx(want, rel=1e-12, abs=1e-12), key
            else:
                assert got == want, key


def test_record_every_keeps_every_mth_and_the_last_sample(alone: list[Run]) -> None:
    sc = _varied()[3]
    full = alone[3]
    thin = simulate(sc, record_every=7, backend="numpy")
    k = sc.steps
    expected = sorted({*range(0, k + 1, 7), k})
    np.testing.assert_array_equal(thin.step, expected)
    np.testing.assert_array_equal(thin.position, full.position[expected])
    np.testing.assert_array_equal(thin.t, full.t[expected])
    assert thin.metrics() == full.metrics()


def test_metrics_only_records_nothing_and_measures_everything(alone: list[Run]) -> None:
    runs = simulate_batch(_varied(), metrics_only=True, backend="numpy")
    for run, full in zip(runs, alone, strict=True):
        assert run.position.shape == (0, run.scenario.formation.count, 3)
        assert run.metrics() == full.metrics()


def test_a_thinned_run_saves_and_loads_with_its_metrics(tmp_path) -> None:
    sc = uavform.load_scenario("narrow-passage", {"simulation.duration": 8.0})
    run = simulate(sc, record_every=10, backend="numpy")
    write_run_folder(run, Path(tmp_path / "r"), figures=False)
    back = uavform.load_run(tmp_path / "r")
    _close(back, run, rtol=0.0)
    assert back.metrics() == run.metrics()


def test_bad_options_are_refused() -> None:
    sc = uavform.load_scenario("open-field", {"simulation.duration": 1.0})
    with pytest.raises(ValueError, match="every"):
        simulate(sc, record_every=0)
    with pytest.raises(ValueError, match="backend"):
        simulate(sc, backend="cuda")  # type: ignore[arg-type]


def test_simulate_batch_is_public_api() -> None:
    assert "simulate_batch" in uavform.__all__
    namespace: dict[str, object] = {}
    exec("from uavform import *", namespace)  # what `import *` users get
    assert namespace["simulate_batch"] is simulate_batch
    scs = [uavform.load_scenario("open-field", {"simulation.duration": 1.0})] * 2
    runs = uavform.simulate_batch(scs, metrics_only=True, backend="numpy")
    assert [r.scenario for r in runs] == scs
