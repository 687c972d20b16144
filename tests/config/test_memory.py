"""Runs too large for memory are refused before they start, with one line that says why."""

from __future__ import annotations

from pathlib import Path

import pytest

import uavform
import uavform.config.memory as memory
from uavform.cli.main import main
from uavform.config.memory import BatchShape, RunTooLargeError, batch_bytes, human_bytes


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)


def test_the_estimate_of_a_small_batch_by_hand() -> None:
    # 2 members of up to 3 UAVs and 4 obstacles, K = 10, every 5th sample recorded: samples
    # 0, 5, 10 and member 1's last (7) → S = 4; the numpy path takes all pairs
    shape = BatchShape(batch=2, uavs=3, obstacles=4, steps=10, steps_each=(10, 7),
                       fused=False, pairs=True, disturbed=False)  # fmt: skip
    assert memory.recorded_samples(10, (10, 7), 5, True) == 4
    state = 2 * 3 * 500  # B·N state
    pairs = 2 * 3 * 3 * 120 + 2 * 3 * 4 * 120  # B·N² pairs, B·N·M UAV–obstacle pairs
    uav_samples = 4 * 2 * 3 * 2 * 4 * 24  # S·B·N × (p, v, u, o) float64 ×3, batch and runs
    member_samples = 4 * (40 + 2 * 2 * (2 * 24 + 1 + 8))  # S × (k, t) + S·B leader, χ, e_c
    assert batch_bytes(shape, 4) == state + pairs + uav_samples + member_samples
    # the fused loop adds (K+1)·B series instead of the pairs
    fused = BatchShape(2, 3, 4, 10, (10, 7), fused=True, pairs=False, disturbed=False)
    assert batch_bytes(fused, 0) == state + 11 * (16 + 2 * 32)


@pytest.mark.parametrize(
    ("n", "text"), [(0, "0 B"), (999, "999 B"), (2_300_000_000_000, "2.3 TB"), (7.2e13, "72 TB")]
)
def test_human_bytes(n: float, text: str) -> None:
    assert human_bytes(n) == text


def test_available_memory_is_read_from_the_system() -> None:
    got = memory.available_memory()
    assert got is not None and 1 << 24 < got < 1 << 50


def test_a_run_that_fits_is_not_refused_and_the_smallest_stride_is_named(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sc = uavform.load_scenario("swarm", {"formation.count": 2000, "simulation.duration": 40.0})
    uavform.engine.loop.check_memory([sc])  # 2,001 samples × 2,000 UAVs: under 1 GB
    monkeypatch.setattr(memory, "available_memory", lambda: 400_000_000)
    with pytest.raises(RunTooLargeError) as err:
        uavform.simulate(sc)
    exc = err.value
    assert (exc.field, exc.uavs, exc.samples) == ("formation.count", 2000, sc.steps + 1)
    assert exc.every is not None and exc.need > exc.available
    for every, fits in ((exc.every, True), (exc.every - 1, False)):
        try:
            uavform.engine.loop.check_memory([sc], record_every=every)
            assert fits, every
        except RunTooLargeError:
            assert not fits, every
    uavform.engine.loop.check_memory([sc], metrics_only=True)


@pytest.mark.parametrize(
    ("override", "field", "advice", "metrics_only"),
    [
        ("formation.count=1000000000", "formation.count", "fly fewer UAVs", False),
        ("formation.count=1000000000", "formation.count", "fly fewer UAVs", True),
        ("simulation.duration=1e9", "simulation.duration", "shorten simulation.duration", False),
        ("simulation.duration=1e9", "simulation.duration", "shorten simulation.duration", True),
        ("formation.count=1000000", "formation.count", "--record-every", False),
    ],
)
def test_the_cli_refuses_a_run_too_large_with_one_error_line(
    override: str, field: str, advice: str, metrics_only: bool, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["run", "swarm" if "1000000" in override else "paper", "--set", override]
    assert main([*args, "--out", "never", *(["--metrics-only"] * metrics_only)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert field in lines[0] and "needs about" in lines[0] and "B of memory" in lines[0]
    assert advice in lines[0]
    assert not Path("never").exists()


def test_compare_and_sweep_refuse_too_large_runs(capsys: pytest.CaptureFixture[str]) -> None:
    big = ["--set", "simulation.duration=1e9"]
    assert main(["compare", "paper", "--variants", "paper", "--no-figures", *big]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error: simulation.duration: ")
    Path("study.toml").write_text(
        'base = "paper"\nsamples = 2\n[grid]\n"simulation.duration" = [1.0, 1e9]\n'
    )
    assert main(["sweep", "study.toml", "--engine", "inline"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.startswith("error: study.toml: run 2 (")
    assert "simulation.duration" in err and not Path("study.sqlite").exists()
