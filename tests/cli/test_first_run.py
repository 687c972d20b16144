"""A first run while numba's kernels are not compiled: numpy flies it, the compile starts in
the background, and stderr says both; compiling says "compiling …" on stderr."""

from __future__ import annotations

import gc
import io
import json
import os
from pathlib import Path

import numba
import pytest
from numba.core.errors import TypingError
from numba.extending import overload

from uavform import load_scenario
from uavform.cli import first_run
from uavform.cli.main import main
from uavform.engine.numba import warm

SHORT = ["--set", "simulation.duration=1.0", "--no-figures", "--no-replay"]


@pytest.fixture
def cold(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The kernels as if not compiled yet; the background compile recorded, not started."""
    started: list[str] = []

    def start() -> int:
        started.append("warm")
        return 4242

    monkeypatch.setattr(warm, "kernels_cached", lambda: False)
    monkeypatch.setattr(warm, "start_background_warm", start)
    return started


def test_a_small_first_run_flies_numpy_and_compiles_in_the_background(
    cold: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert first_run.pick_backend(load_scenario("paper"), "auto") == "numpy"
    assert cold == ["warm"]
    err = capsys.readouterr().err
    assert "flies on numpy" in err and "process 4242" in err and "--backend numba" in err


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_an_engine_asked_for_is_the_engine_taken(cold: list[str], backend: str) -> None:
    assert first_run.pick_backend(load_scenario("paper"), backend) == backend
    assert cold == []


def test_a_run_numpy_would_fly_slowly_waits_for_the_compile(cold: list[str]) -> None:
    sc = load_scenario("swarm", {"formation.count": 2000})
    assert first_run.numpy_seconds(sc) > first_run.NUMPY_BUDGET
    assert first_run.pick_backend(sc, "auto") == "auto"
    assert cold == []


def test_compiled_kernels_and_custom_controllers_are_left_alone(
    monkeypatch: pytest.MonkeyPatch, cold: list[str]
) -> None:
    sc = load_scenario("paper")
    assert first_run.pick_backend(sc, "auto", custom=True) == "auto"
    monkeypatch.setattr(warm, "kernels_cached", lambda: True)
    assert first_run.pick_backend(sc, "auto") == "auto"
    assert cold == []


def test_the_numpy_estimate_grows_with_samples_uavs_and_obstacles() -> None:
    base = first_run.numpy_seconds(load_scenario("paper"))
    longer = first_run.numpy_seconds(load_scenario("paper", {"simulation.duration": 64.0}))
    more = first_run.numpy_seconds(load_scenario("paper", {"formation.count": 50}))
    crowded = first_run.numpy_seconds(load_scenario("pole-forest"))
    assert longer == pytest.approx(2 * base, rel=1e-3)
    assert more > 1.5 * base
    assert crowded > first_run.numpy_seconds(
        load_scenario("pole-forest", {"simulation.duration": 1.0})
    )


def test_uavform_run_records_the_engine_that_flew(
    cold: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "paper", "--out", str(tmp_path / "r"), *SHORT]) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["provenance"]["backend"] == "numpy"
    assert "flies on numpy" in capsys.readouterr().err


def test_a_compile_says_so_once_and_how_long_it_took() -> None:
    @numba.njit  # a function of this test's own: its first call compiles
    def twice(x: float) -> float:
        return 2.0 * x

    out = io.StringIO()
    with warm.compile_notice("a test kernel", out):
        assert twice(1.5) == 3.0
        assert twice(2.5) == 5.0
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("compiling a test kernel")
    assert lines[1].startswith("compiled a test kernel in")
    quiet = io.StringIO()
    with warm.compile_notice("a test kernel", quiet):
        twice(3.5)  # compiled already: nothing to say
    assert quiet.getvalue() == ""


def test_the_warm_up_leaves_the_whole_run_loop_in_the_cache() -> None:
    warm.warm(("loop",))  # the test session's warm-up did it already: a cache load
    assert warm.kernels_cached()


def test_warm_refuses_an_unknown_part() -> None:
    with pytest.raises(ValueError, match="unknown everything"):
        warm.warm(("everything",))


def _probe() -> None:
    """A function whose compiled form records, while numba types it, whether the cyclic
    garbage collector runs."""


_COLLECTING: list[bool] = []


@overload(_probe)
def _probe_typed() -> object:
    _COLLECTING.append(gc.isenabled())
    return lambda: None


def test_the_collector_pauses_while_a_notice_compiles_and_comes_back() -> None:
    @numba.njit
    def probed(x: float) -> float:
        _probe()
        return x

    assert gc.isenabled()
    with warm.compile_notice("a probe", io.StringIO()):
        assert probed(1.0) == 1.0
    assert _COLLECTING == [False]
    assert gc.isenabled()


def test_the_collector_comes_back_after_a_failed_compile() -> None:
    @numba.njit
    def broken(x: float) -> float:
        return x.no_such_attribute  # type: ignore[attr-defined,no-any-return]

    with pytest.raises(TypingError), warm.compile_notice("x", io.StringIO()):
        broken(1.0)
    assert gc.isenabled()
    gc.disable()  # a caller that had paused it keeps it paused
    try:
        with pytest.raises(TypingError), warm.compile_notice("x", io.StringIO()):
            broken(2.0)
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_a_notice_inside_another_says_nothing() -> None:
    @numba.njit
    def thrice(x: float) -> float:
        return 3.0 * x

    outer, inner = io.StringIO(), io.StringIO()
    with warm.compile_notice("outer", outer), warm.compile_notice("inner", inner):
        assert thrice(1.0) == 3.0
    assert outer.getvalue().startswith("compiling outer")
    assert inner.getvalue() == ""


def test_a_background_compile_is_not_started_twice(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    started: list[list[str]] = []

    class Child:
        pid = os.getpid()  # a process that is alive: this one

    def popen(args: list[str], **kwargs: object) -> Child:
        started.append(args)
        return Child()

    monkeypatch.delenv(warm.BACKGROUND_ENV, raising=False)
    monkeypatch.setattr(warm.subprocess, "Popen", popen)
    monkeypatch.setattr(warm, "_warming_file", lambda: tmp_path / "warming.pid")
    assert warm.start_background_warm() == os.getpid()
    assert warm.start_background_warm() == os.getpid()  # still running: not started again
    assert len(started) == 1 and started[0][1:3] == ["-m", "uavform.engine.numba.warm"]
    (tmp_path / "warming.pid").write_text("999999999")  # a process that ended
    warm.start_background_warm()
    assert len(started) == 2
    monkeypatch.setenv(warm.BACKGROUND_ENV, "0")
    assert warm.start_background_warm() is None
    assert len(started) == 2
