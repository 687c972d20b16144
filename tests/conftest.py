"""Shared test configuration: a modest, deterministic hypothesis profile for a fast suite, and
the compiled kernels compiled once before the tests start."""

import os
import subprocess
import sys

import pytest
from _pytest.runner import runtestprotocol
from hypothesis import HealthCheck, settings

from uavform.engine.numba.room import roomy

settings.register_profile(
    "uavform",
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("uavform")

# no test starts a compile that outlives it (uavform.engine.numba.warm.start_background_warm)
os.environ["UAVFORM_BACKGROUND_COMPILE"] = "0"


def pytest_sessionstart(session: pytest.Session) -> None:
    """Compile the compiled backend's kernels once, before any test (and, under xdist, in
    the controller before its workers start): every worker then loads them from numba's disk
    cache instead of compiling the same kernels at the same time. Two processes share the
    work (the whole-run loop and one member's UAVs across threads here; the per-sample and
    learning-environment kernels, then the threaded batches, in a child). Nothing is tested
    here: a kernel that fails to compile fails its tests."""
    if hasattr(session.config, "workerinput"):  # an xdist worker: the controller did it
        return
    try:
        from uavform.engine.numba import warm
        from uavform.engine.numba.notice import noticed
    except ImportError:  # no numba: the tests of the compiled backend skip or say why
        return
    child = subprocess.Popen(
        [sys.executable, "-m", "uavform.engine.numba.warm", "--parts", "step,threads"]
    )
    try:
        noticed(warm.warm, ("loop", "wide"), what="the compiled kernels for the tests")
    finally:
        child.wait()


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> bool:
    """Run every test (set-up, call, tear-down) as pytest does, from a roomy frame: a kernel
    that a test compiles then compiles without thrashing CPython's frame stack
    (:mod:`uavform.engine.numba.room`)."""
    item.ihook.pytest_runtest_logstart(nodeid=item.nodeid, location=item.location)
    roomy(runtestprotocol, item, nextitem=nextitem)
    item.ihook.pytest_runtest_logfinish(nodeid=item.nodeid, location=item.location)
    return True
