"""Where a sweep's batches run: this process, local worker processes, or a Dask cluster.

Contract: every engine runs the same function on the same batches — by default
:func:`simulate_members` (through :func:`sweep_work`; a study of its own, such as the suite,
passes another :data:`Work` of the same shape), which simulates a batch's scenarios (given as
resolved TOML, so what runs is exactly what the database stores) with ``simulate_batch(...,
metrics_only=True)`` and, when the batch raises, retries its members one by one so that one bad
run is ``failed`` and the rest are ``done``. :meth:`Engine.run` yields ``(batch, outcomes)`` as
batches finish, keeping a bounded number in flight; a batch lost with its worker (a crash, a
killed process) is split and retried, each member up to :data:`MAX_ATTEMPTS` times. Engines
never touch the database.
"""

from __future__ import annotations

import concurrent.futures as cf
import importlib
import multiprocessing
import os
import sys
import threading
import time
import tomllib
import traceback
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any

from uavform.config.scenario import Scenario
from uavform.controllers.loader import ControllerSpec, by_params, made_for
from uavform.engine.loop import simulate_batch
from uavform.results.provenance import run_provenance
from uavform.results.run import Run
from uavform.sweep.store import Outcome

__all__ = [
    "MAX_ATTEMPTS",
    "START_TIMEOUT",
    "Batch",
    "DaskEngine",
    "Engine",
    "EngineStartError",
    "InlineEngine",
    "LocalEngine",
    "Work",
    "error_text",
    "failed_outcome",
    "fly_grouped",
    "one_thread",
    "simulate_members",
    "sweep_work",
    "worker_ready",
]

#: Tries of a single run whose worker was lost before it is recorded as ``failed``.
MAX_ATTEMPTS = 3

#: Characters of a traceback kept in the ``error`` column.
_ERROR_CHARS = 4000


@dataclass(frozen=True)
class Batch:
    """Runs simulated together: ids and resolved scenario TOML, in run order; ``context``
    what the :data:`Work` needs beside them (picklable; ``None`` for a sweep)."""

    index: int
    run_ids: tuple[str, ...]
    tomls: tuple[str, ...]
    attempt: int = 1
    context: Any = None


def error_text(exc: BaseException) -> str:
    """The traceback of ``exc``, its last :data:`_ERROR_CHARS` characters (for ``error``)."""
    text = "".join(traceback.format_exception(exc)).strip()
    return text if len(text) <= _ERROR_CHARS else "…" + text[-_ERROR_CHARS:]


def _simulate(
    run_ids: Sequence[str],
    scenarios: Sequence[Scenario],
    backend: str,
    controller: ControllerSpec | None,
) -> list[Outcome]:
    t0 = time.perf_counter()
    runs = fly_grouped(scenarios, controller, metrics_only=True, backend=backend)
    wall = (time.perf_counter() - t0) / len(runs)
    return [
        Outcome(i, "done", r.metrics(), None, wall, r.provenance)
        if r.fault is None  # a run a non-finite number stopped is no result: failed, its cause
        else Outcome(i, "failed", None, r.fault.text(), wall, r.provenance)
        for i, r in zip(run_ids, runs, strict=True)
    ]


def fly_grouped(
    scenarios: Sequence[Scenario], controller: ControllerSpec | None, **options: Any
) -> list[Run]:
    """``simulate_batch(scenarios, **options)`` with ``controller`` (``None``: the built-in
    one) made once per distinct ``[controller.params]`` of the members, each group in one
    batch; the runs in the order of ``scenarios``."""
    runs: dict[int, Run] = {}
    for params, members in by_params([sc.controller.params for sc in scenarios]):
        made = made_for(controller, params)
        flown = simulate_batch([scenarios[i] for i in members], controller=made, **options)
        runs.update(zip(members, flown, strict=True))
    return [runs[i] for i in range(len(scenarios))]


def failed_outcome(run_id: str, exc: BaseException) -> Outcome:
    """A run that raised: the code that tried it is known, no backend ran it to the end."""
    return Outcome(run_id, "failed", None, error_text(exc), 0.0, run_provenance(None, None))


def one_thread() -> None:
    """Parallelism is across workers: keep each worker's compiled kernels on one thread (which
    also makes results independent of the worker's core count)."""
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # read when numba is first imported
    numba = sys.modules.get("numba")
    if numba is not None:
        numba.set_num_threads(1)


def simulate_members(
    run_ids: Sequence[str],
    tomls: Sequence[str],
    backend: str = "auto",
    single_thread: bool = True,
    controller: ControllerSpec | None = None,
) -> list[Outcome]:
    """Simulate one batch and return one :class:`~uavform.sweep.store.Outcome` per member.

    Runs in a worker (``single_thread``: limit the compiled kernels to one thread) with
    ``controller`` (``None``: the built-in one; a spec carries its source, so the worker
    needs no copy of the file). A member
    whose TOML does not load, or whose simulation raises when run alone, is ``failed`` with
    the traceback; the others are ``done``.
    """
    if single_thread:
        one_thread()
    outcomes: dict[str, Outcome] = {}
    ids, scenarios = [], []
    for run_id, text in zip(run_ids, tomls, strict=True):
        try:
            scenarios.append(Scenario.model_validate(tomllib.loads(text)))
            ids.append(run_id)
        except Exception as exc:
            outcomes[run_id] = failed_outcome(run_id, exc)
    if ids:
        try:
            outcomes.update((o.run_id, o) for o in _simulate(ids, scenarios, backend, controller))
        except Exception as batch_exc:
            if len(ids) == 1:
                outcomes[ids[0]] = failed_outcome(ids[0], batch_exc)
            else:  # find the bad member(s): run each alone
                for run_id, sc in zip(ids, scenarios, strict=True):
                    try:
                        outcomes[run_id] = _simulate([run_id], [sc], backend, controller)[0]
                    except Exception as exc:
                        outcomes[run_id] = failed_outcome(run_id, exc)
    return [outcomes[i] for i in run_ids]


#: What a worker does with one batch: ``work(batch, backend, controller, single_thread)`` →
#: one :class:`~uavform.sweep.store.Outcome` per member, in order. A module-level function,
#: so that worker processes and Dask can pickle it by name.
Work = Callable[[Batch, str, ControllerSpec | None, bool], list[Outcome]]


def sweep_work(
    batch: Batch, backend: str, controller: ControllerSpec | None, single_thread: bool
) -> list[Outcome]:
    """A sweep's :data:`Work`: :func:`simulate_members` of the batch."""
    return simulate_members(batch.run_ids, batch.tomls, backend, single_thread, controller)


class Engine(ABC):
    """Submits batches and yields them as they finish; subclasses say where they run."""

    #: The controller of the batches being run (``None``: the built-in one).
    controller: ControllerSpec | None = None
    #: What a worker does with each batch (set by :meth:`run`).
    work: Work = staticmethod(sweep_work)

    name = "engine"
    #: Worker processes (or threads of a cluster) the batches are spread over.
    workers = 1
    #: Batches kept in flight (a few per worker, so no worker waits for the next).
    slots = 1

    @abstractmethod
    def _submit(self, batch: Batch, backend: str) -> Any: ...

    @abstractmethod
    def _wait(self, futures: list[Any]) -> set[Any]:
        """Block until at least one of ``futures`` is finished; return the finished ones."""

    def _result(self, future: Any) -> list[Outcome]:
        return list(future.result())

    def _lost(self, exc: BaseException) -> None:  # noqa: B027 - optional hook
        """Called when a batch was lost to ``exc`` (not a run failing): repair the engine."""

    def _cancel(self, futures: list[Any]) -> None:
        for f in futures:
            f.cancel()

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release workers and connections."""

    def __enter__(self) -> Engine:
        return self

    def _start(self) -> None:
        """Make sure the workers can start before any batch is given to them (raises
        :class:`EngineStartError`); nothing to do where no process starts."""
        return

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run(
        self,
        batches: Iterable[Batch],
        backend: str,
        controller: ControllerSpec | None = None,
        work: Work = sweep_work,
    ) -> Iterator[tuple[Batch, list[Outcome]]]:
        """Yield ``(batch, outcomes)`` as batches finish, in any order; each batch is given to
        ``work`` in a worker."""
        self.controller = controller
        self.work = work
        self._start()
        source = iter(batches)
        retry: deque[Batch] = deque()
        inflight: dict[Any, Batch] = {}
        exhausted = False

        def fill() -> None:
            nonlocal exhausted
            while len(inflight) < self.slots:
                if retry:
                    batch = retry.popleft()
                elif not exhausted:
                    nxt = next(source, None)
                    if nxt is None:
                        exhausted = True
                        return
                    batch = nxt
                else:
                    return
                inflight[self._submit(batch, backend)] = batch

        try:
            fill()
            while inflight:
                for future in self._wait(list(inflight)):
                    batch = inflight.pop(future)
                    try:
                        outcomes = self._result(future)
                    except Exception as exc:  # the worker, not the run, failed
                        self._lost(exc)
                        if len(batch.run_ids) > 1:
                            retry.extend(
                                Batch(batch.index, (i,), (t,), batch.attempt + 1, batch.context)
                                for i, t in zip(batch.run_ids, batch.tomls, strict=True)
                            )
                        elif batch.attempt < MAX_ATTEMPTS:
                            retry.append(replace(batch, attempt=batch.attempt + 1))
                        else:
                            lost = f"lost with its worker {batch.attempt} times: {error_text(exc)}"
                            yield batch, [Outcome(batch.run_ids[0], "failed", None, lost, 0.0)]
                        continue
                    yield batch, outcomes
                fill()
        finally:
            self._cancel(list(inflight))


class EngineStartError(RuntimeError):
    """The engine's workers could not start: nothing ran, nothing was recorded."""


def worker_ready() -> int:
    """What a new worker answers first (its process id): proof that it started."""
    return os.getpid()


#: How long the workers of a local engine may take to start, s (they import uavform).
START_TIMEOUT = 300.0


class InlineEngine(Engine):
    """Runs each batch in this process, one at a time (debugging, profiling, tests)."""

    name = "inline"

    def _submit(self, batch: Batch, backend: str) -> Any:
        future: cf.Future[list[Outcome]] = cf.Future()
        try:
            outcomes = self.work(batch, backend, self.controller, False)
            future.set_result(outcomes)
        except Exception as exc:
            future.set_exception(exc)
        return future

    def _wait(self, futures: list[Any]) -> set[Any]:
        return set(futures)


def _watch_parent(pid: int) -> None:
    """Worker initialiser: exit when the sweep process is gone (e.g. killed with -9), so no
    orphan keeps computing results nobody will write."""
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(0.5)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                pass
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="uavform-parent-watch", daemon=True).start()


class LocalEngine(Engine):
    """``workers`` processes on this machine (:class:`concurrent.futures.ProcessPoolExecutor`).

    Workers start from a fork server that has already imported uavform (no threads are forked,
    start-up is fast); where there is none they are spawned.
    """

    name = "local"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.slots = 2 * workers
        methods = multiprocessing.get_all_start_methods()
        self.context = multiprocessing.get_context(
            "forkserver" if "forkserver" in methods else "spawn"
        )
        if "forkserver" in methods:
            self.context.set_forkserver_preload(["uavform.sweep.engines"])
        self.pool = self._new_pool()
        self._started = False  # set once a worker has answered (:meth:`_start`)

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=self.context,
            initializer=_watch_parent,
            initargs=(os.getpid(),),
        )

    def _start(self) -> None:
        """One answer from a new worker, or :class:`EngineStartError`: a worker that dies
        while starting would otherwise fail every batch as "lost with its worker"."""
        if self._started:
            return
        try:
            self.pool.submit(worker_ready).result(timeout=START_TIMEOUT)
        except cf.BrokenExecutor as exc:
            raise EngineStartError(
                "the local engine's worker processes died while starting "
                f"({type(exc).__name__}), before any run: nothing was run or recorded. A "
                "sweep started from a Python script must keep that script's work under "
                '`if __name__ == "__main__":`, since each worker imports the script again '
                "to start"
            ) from None
        except cf.TimeoutError:
            raise EngineStartError(
                f"the local engine's worker processes did not start within {START_TIMEOUT:g} s"
            ) from None
        self._started = True

    def _submit(self, batch: Batch, backend: str) -> Any:
        try:
            return self.pool.submit(self.work, batch, backend, self.controller, True)
        except cf.BrokenExecutor:
            self._lost(cf.BrokenExecutor())
            return self.pool.submit(self.work, batch, backend, self.controller, True)

    def _wait(self, futures: list[Any]) -> set[Any]:
        return set(cf.wait(futures, return_when=cf.FIRST_COMPLETED).done)

    def _lost(self, exc: BaseException) -> None:
        # every batch in flight on a broken pool reports it: replace the pool once
        if isinstance(exc, cf.BrokenExecutor) and getattr(self.pool, "_broken", True):
            broken = self.pool
            self.pool = self._new_pool()
            broken.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskEngine(Engine):
    """The batches as tasks of a ``dask.distributed`` scheduler at ``address``, or of a
    :class:`~distributed.LocalCluster` of ``workers`` single-threaded processes started on
    loopback when ``address`` is ``None``."""

    name = "dask"

    def __init__(self, address: str | None, workers: int) -> None:
        distributed: Any = importlib.import_module("distributed")  # untyped; imported on use

        self._wait_any = distributed.wait
        self.cluster: Any = None
        if address is None:
            self.cluster = distributed.LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            self.client: Any = distributed.Client(self.cluster)
        else:
            self.client = distributed.Client(address, timeout=10)
        self.address = str(self.client.scheduler.address)
        self.workers = sum(self.client.nthreads().values()) or workers
        self.slots = 2 * self.workers

    def _submit(self, batch: Batch, backend: str) -> Any:
        return self.client.submit(self.work, batch, backend, self.controller, True, pure=False)

    def _wait(self, futures: list[Any]) -> set[Any]:
        return set(self._wait_any(futures, return_when="FIRST_COMPLETED").done)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()
