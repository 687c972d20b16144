"""Shared test configuration: a modest, deterministic hypothesis profile for a fast suite."""

from hypothesis import HealthCheck, settings

settings.register_profile(
    "uavform",
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("uavform")
