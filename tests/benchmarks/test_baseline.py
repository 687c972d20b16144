"""The benchmark's plain-loop baseline (benchmarks/baseline.py) is the same model as the library.

Correctness only: the benchmark's "× baseline" figures mean something only if both agree.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import uavform

BASELINE = Path(__file__).resolve().parents[2] / "benchmarks" / "baseline.py"


@pytest.fixture(scope="module")
def baseline():
    spec = importlib.util.spec_from_file_location("uavform_bench_baseline", BASELINE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being built
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


#: 1 s of ``paper`` as it is (V-shape, no term but tracking active), and 1 s started at the
#: narrow passage with a wider ``d_col``: flag, smoothing, obstacle and inter-UAV terms active.
CASES = {
    "paper": {},
    "paper-at-passage": {"leader.start": [110.0, 0.0, 20.0], "control.d_col": 20.0},
}


@pytest.mark.parametrize("backend", ["numpy", "auto"])
@pytest.mark.parametrize("overrides", CASES.values(), ids=CASES.keys())
def test_baseline_matches_simulate_on_one_second_of_paper(baseline, backend, overrides):
    sc = uavform.load_scenario("paper", {"simulation.duration": 1.0, **overrides})
    ref = baseline.simulate_baseline(sc)
    run = uavform.simulate(sc, backend=backend)
    assert ref.samples == len(run.t) == sc.steps + 1
    np.testing.assert_allclose(ref.position, run.position[-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ref.velocity, run.velocity[-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ref.leader_position, run.leader_position[-1], rtol=0, atol=1e-9)
    assert ref.single_file_samples == int(run.mode.sum())
