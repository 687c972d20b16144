"""How much memory a batch needs and how much this machine has, so that a run that cannot fit
is refused before it allocates anything.

Contract: :func:`batch_bytes` estimates the peak bytes of one :func:`uavform.simulate_batch`
call from the batch's sizes alone; :func:`check_batch` compares it with
:func:`available_memory` and raises :class:`RunTooLargeError` (a ``ValueError`` naming the field to
change) when it does not fit. The per-item costs are measured on this code (peak of numpy's
allocations, ``tracemalloc``), rounded up; the estimate is meant to be within a small factor,
not exact. Nothing here imports the rest of uavform.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "SCENARIO_BYTES_PER_UAV",
    "BatchShape",
    "RunTooLargeError",
    "available_memory",
    "batch_bytes",
    "check_batch",
    "human_bytes",
    "recorded_samples",
]

#: Bytes per UAV of a validated scenario with generated offsets (Python tuples for O_V, O_L
#: and the start positions; measured 585 B for the paper's layout with 10⁶ UAVs).
SCENARIO_BYTES_PER_UAV = 600
#: Bytes per member-UAV ``B·N``: state, parameters and one sample's temporaries (measured about
#: 400 B on the compiled per-sample path).
PER_UAV = 500
#: Bytes per ordered UAV pair ``B·N²`` on the numpy path, whose repulsion and separation take
#: all pairs at once (measured 114 B).
PER_PAIR_NUMPY = 120
#: Bytes per UAV–obstacle pair ``B·N·M`` on the numpy path (arrays of the same build).
PER_OBSTACLE_NUMPY = 120
#: Bytes per recorded UAV-sample: position, velocity, command and offset (4 × 3 float64) in the
#: batch recording and again in each member's ``Run``.
PER_RECORDED_UAV_SAMPLE = 2 * 4 * 24
#: The same for the disturbance trace (perceived position and velocity, wind, applied
#: acceleration, failed flag) of a disturbed batch.
PER_RECORDED_DISTURBED_UAV_SAMPLE = 2 * (4 * 24 + 1)
#: Bytes per recorded member-sample ``S·B``: leader position and velocity, χ, ``e_c``, twice.
PER_RECORDED_MEMBER_SAMPLE = 2 * (2 * 24 + 1 + 8)
#: Bytes per recorded sample ``S``: the sample indices and times.
PER_RECORDED_SAMPLE = 40
#: Bytes per member-sample ``(K+1)·B`` of the series the whole-run compiled loop keeps for the
#: windows and recoveries (χ, worst position error, and the masks read from them; measured
#: 43 B per sample for one member, with :data:`PER_SERIES_SAMPLE`).
PER_SERIES_MEMBER_SAMPLE = 32
#: Bytes per sample ``K+1`` of that loop: the recording slot and sample index of each sample.
PER_SERIES_SAMPLE = 16
#: A batch smaller than this is never checked (reading the free memory costs a file read).
_ALWAYS_FITS = 1 << 28

_UNITS = ("B", "kB", "MB", "GB", "TB", "PB", "EB")


def human_bytes(n: float) -> str:
    """``n`` bytes in decimal units with two significant digits: ``"2.3 TB"``, ``"72 TB"``."""
    value, unit = float(n), 0
    while value >= 999.5 and unit < len(_UNITS) - 1:
        value /= 1000.0
        unit += 1
    text = f"{value:.2g}" if value < 10 else f"{value:.0f}"
    return f"{text} {_UNITS[unit]}"


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation without swapping: ``MemAvailable`` of
    ``/proc/meminfo``, else the free physical pages (``os.sysconf``); ``None`` when unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024  # the file says kB and means KiB
    except (OSError, ValueError, IndexError):
        pass
    for pages in ("SC_AVPHYS_PAGES", "SC_PHYS_PAGES"):
        try:
            return int(os.sysconf(pages)) * int(os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            continue
    return None


def recorded_samples(steps: int, steps_each: Sequence[int], every: int, record: bool) -> int:
    """``S``, the samples a batch records: every ``every``-th of ``0 … K`` and each member's
    last sample ``K_b`` (none when ``record`` is false); ``steps`` is ``K = max K_b``."""
    if not record:
        return 0
    return steps // every + 1 + len({k for k in steps_each if k % every})


@dataclass(frozen=True)
class BatchShape:
    """The sizes a batch's memory depends on: ``batch`` members ``B``, ``uavs`` ``N`` and
    ``obstacles`` ``M·S`` (obstacle slots times parts per obstacle, the largest member's),
    ``steps`` ``K`` and the members' ``steps_each`` ``K_b``; ``fused``: the whole-run compiled
    loop, which keeps ``(K+1, B)`` series;
    ``pairs``: the numpy path, which takes all UAV pairs at once; ``disturbed``: a
    ``[disturbances]`` trace is recorded too."""

    batch: int
    uavs: int
    obstacles: int
    steps: int
    steps_each: tuple[int, ...]
    fused: bool
    pairs: bool
    disturbed: bool


def _parts(shape: BatchShape, recorded: int) -> tuple[int, int, int]:
    """Bytes that grow with the UAVs only, with the samples only, and with both."""
    b, n, m = shape.batch, shape.uavs, shape.obstacles
    per_uav = b * n * PER_UAV
    if shape.pairs:
        per_uav += b * n * n * PER_PAIR_NUMPY + b * n * m * PER_OBSTACLE_NUMPY
    samples = shape.steps + 1
    per_sample = recorded * (PER_RECORDED_SAMPLE + b * PER_RECORDED_MEMBER_SAMPLE)
    if shape.fused:
        per_sample += samples * (PER_SERIES_SAMPLE + b * PER_SERIES_MEMBER_SAMPLE)
    per_uav_sample = PER_RECORDED_UAV_SAMPLE
    if shape.disturbed:
        per_uav_sample += PER_RECORDED_DISTURBED_UAV_SAMPLE
    return per_uav, per_sample, recorded * b * n * per_uav_sample


def batch_bytes(shape: BatchShape, recorded: int) -> int:
    """Estimated peak bytes of simulating ``shape`` recording ``recorded`` samples ``S``.

    The sum of the state ``B·N`` (and on the numpy path the pairs ``B·N²`` and
    UAV–obstacle pairs ``B·N·M``), the recording ``S·B·N`` UAV-samples and ``S·B``
    member-samples, and the fused loop's ``(K+1)·B`` series; the costs are the module's
    constants, bytes.
    """
    return sum(_parts(shape, recorded))


class RunTooLargeError(ValueError):
    """A batch that would need more memory than the machine has; raised before it starts.

    ``field`` is the scenario field to change (``formation.count`` or
    ``simulation.duration``); ``need`` and ``available`` bytes; ``uavs``, ``samples`` (``K+1``)
    and ``batch`` the sizes; ``recording`` whether samples were to be recorded;
    ``every`` the smallest recording stride that would fit (``None``: none does) and
    ``bare`` the bytes needed recording nothing (``None`` when nothing was to be recorded).
    """

    def __init__(
        self,
        field: str,
        need: int,
        available: int,
        shape: BatchShape,
        every: int | None,
        bare: int | None,
    ) -> None:
        self.field, self.need, self.available = field, need, available
        self.uavs, self.samples, self.batch = shape.uavs, shape.steps + 1, shape.batch
        self.recording, self.every, self.bare = bare is not None, every, bare
        super().__init__(self.message(("record_every=M", "metrics_only=True")))

    def message(self, options: tuple[str, str] | None = None) -> str:
        """One line: the field, the memory needed and had, and what to do. ``options`` spell
        the recording stride (``M`` stands for the number) and the record-nothing switch
        (``None``: recording options are not offered)."""
        members = f" in each of {self.batch} scenarios" if self.batch > 1 else ""
        head = (
            f"{self.field}: a run of {self.uavs} UAVs{members} for {self.samples} samples needs "
            f"about {human_bytes(self.need)} of memory (this machine has "
            f"{human_bytes(self.available)} available)"
        )
        fewer = "fly fewer UAVs" if self.field == "formation.count" else f"shorten {self.field}"
        if self.batch > 1:
            fewer += " or simulate fewer scenarios at once"
        if not self.recording or options is None:
            return f"{head}; {fewer}"
        stride, nothing = options
        if self.bare is not None and self.bare > self.available:
            return f"{head}; even recording nothing it needs {human_bytes(self.bare)}: {fewer}"
        record = f"{nothing}"
        if self.every is not None:
            every = stride.replace("M", str(self.every))
            record = f"{every} (or more) or {nothing}"
        return f"{head}; record fewer samples with {record}, or {fewer}"


def check_batch(shape: BatchShape, every: int, record: bool) -> None:
    """Raise :class:`RunTooLargeError` when simulating ``shape`` (recording every ``every``-th
    sample, or none) needs more than :func:`available_memory`; never when that is unknown."""
    recorded = recorded_samples(shape.steps, shape.steps_each, every, record)
    need = batch_bytes(shape, recorded)
    if need < _ALWAYS_FITS:
        return
    available = available_memory()
    if available is None or need <= available:
        return
    per_uav, per_sample, _ = _parts(shape, recorded)
    field = "simulation.duration" if per_sample > per_uav else "formation.count"
    bare = batch_bytes(shape, 0) if record else None
    stride = None
    if bare is not None and bare <= available:
        lo, hi = every + 1, max(every + 1, shape.steps)  # the smallest stride that fits
        while lo < hi:
            mid = (lo + hi) // 2
            fits = batch_bytes(shape, recorded_samples(shape.steps, shape.steps_each, mid, True))
            lo, hi = (lo, mid) if fits <= available else (mid + 1, hi)
        fits = batch_bytes(shape, recorded_samples(shape.steps, shape.steps_each, lo, True))
        stride = lo if fits <= available else None
    raise RunTooLargeError(field, need, available, shape, stride, bare)
