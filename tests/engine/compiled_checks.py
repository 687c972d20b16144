"""Comparisons of the compiled backend with the numpy reference, shared by the engine tests:
whole-run arrays and measures within ``RTOL`` of their scale."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from uavform.config.scenario import Scenario
from uavform.engine import reference
from uavform.engine.loop import simulate_batch
from uavform.results.run import Run

#: Relative tolerance of compiled against numpy: 1e-12 of each quantity's scale.
RTOL = 1e-12
SAMPLE_FIELDS = [f.name for f in fields(reference.Sample)]
RUN_ARRAYS = [
    f.name
    for f in fields(Run)
    if f.name not in ("scenario", "summary", "disturbance", "diagnostics", "provenance")
]


def assert_run_close(a: np.ndarray | None, b: np.ndarray | None, what: str) -> None:
    """Booleans equal; floats within ``RTOL`` of the array's largest finite magnitude, ``NaN``
    and ``inf`` in the same places; an optional array (``None``) on both sides or neither.

    The whole-run loop takes ``exp`` from the C library, which differs from numpy's in the last
    bit now and then; a command that is a near-cancelling sum of such terms (−0.0089 out of
    terms of 10 m/s²) then differs by 1e-12 of itself but by 1e-15 of the terms.
    """
    if a is None or b is None:
        assert a is None and b is None, f"{what}: present on one side only"
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, what
    if a.dtype == bool:
        np.testing.assert_array_equal(a, b, err_msg=what)
        return
    finite = np.abs(b[np.isfinite(b)])
    scale = float(finite.max()) if finite.size else 0.0
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * scale, equal_nan=True, err_msg=what)


def assert_summary_close(a: dict[str, Any], b: dict[str, Any]) -> None:
    """Run measures equal; floats to ``RTOL`` relative (of themselves, or of 1 m near 0)."""
    assert a.keys() == b.keys()
    for key in a:
        x, y = a[key], b[key]
        if isinstance(y, float) and isinstance(x, float):
            assert x == pytest.approx(y, rel=RTOL, abs=RTOL), key
        else:
            assert x == y, key


def assert_batch_matches_numpy(scenarios: Sequence[Scenario]) -> tuple[list[Run], list[Run]]:
    """``simulate_batch`` of ``scenarios`` on numba and on numpy: every run's arrays
    (:func:`assert_run_close`) and measures (:func:`assert_summary_close`) agree. Returns the
    runs, numba's first."""
    a = simulate_batch(scenarios, backend="numba")
    b = simulate_batch(scenarios, backend="numpy")
    for ra, rb in zip(a, b, strict=True):
        for field in RUN_ARRAYS:
            assert_run_close(getattr(ra, field), getattr(rb, field), field)
        assert_summary_close(ra.summary, rb.summary)
    return a, b
