"""Saying "compiling …" on stderr while numba compiles, terminal or not, and compiling with
Python's cyclic garbage collector paused.

Contract: :func:`compile_notice` is a context manager; when a numba compilation starts inside
it (numba's ``numba:compile`` event, which a load from the disk cache does not raise), it
prints one line on its stream (stderr) and, when the context ends, how long the compiling
took. Nested notices speak once. Used around every compiled entry point of the engine.

While a compilation inside it runs, the cyclic garbage collector is paused (``gc.disable``);
when the outermost compilation ends (or fails) it is restored as it was, and it runs once
when the notice ends. numba's compiler builds millions of small objects, and the collector's
passes over them took a fifth of a compile (``paper``'s loop: 32–36 s with it, 26 s without,
measured); the cyclic garbage they leave is freed by that one pass (the process grows by
about 0.4 GiB during that compile instead).
"""

from __future__ import annotations

import contextlib
import contextvars
import gc
import sys
import time
from collections.abc import Callable, Iterator
from typing import TextIO, TypeVar

from numba.core import event

from uavform.engine.numba.room import roomy

__all__ = ["compile_notice", "noticed"]

_R = TypeVar("_R")

#: Whether a :func:`compile_notice` is active in this context (an inner one then says nothing).
_NOTICING: contextvars.ContextVar[bool] = contextvars.ContextVar("noticing", default=False)


class _Notice(event.Listener):
    """Prints one line when the first compilation inside it starts, and how long it took."""

    def __init__(self, what: str, stream: TextIO) -> None:
        self.what, self.stream = what, stream
        self.depth, self.started = 0, 0.0
        self.compiled = False
        self.collecting = False  # whether the collector ran when the compilation started

    def on_start(self, e: event.Event) -> None:
        """A compilation starts (nested ones count once): the collector pauses."""
        if self.depth == 0:
            self.collecting = gc.isenabled()
            gc.disable()
        if self.depth == 0 and not self.compiled:
            self.compiled, self.started = True, time.perf_counter()
            print(
                f"compiling {self.what} (once: numba keeps them in its cache; the first "
                "compile takes half a minute or more, see docs/performance.md) …",
                file=self.stream,
                flush=True,
            )
        self.depth += 1

    def on_end(self, e: event.Event) -> None:
        """A compilation ends (the outermost: the collector as it was)."""
        self.depth -= 1
        if self.depth == 0 and self.collecting:
            gc.enable()


@contextlib.contextmanager
def compile_notice(
    what: str = "the compiled kernels", stream: TextIO | None = None
) -> Iterator[None]:
    """Within this context, say on ``stream`` (stderr) when numba starts compiling — whether
    or not it is a terminal — and how long the compiling took, once it is done. Inside
    another notice, this one says nothing (the outer one speaks for both)."""
    if _NOTICING.get():
        yield
        return
    notice = _Notice(what, sys.stderr if stream is None else stream)
    token = _NOTICING.set(True)
    try:
        with event.install_listener("numba:compile", notice):
            yield
    finally:
        _NOTICING.reset(token)
        if notice.depth > 0 and notice.collecting:  # a compilation that never ended
            gc.enable()
    if notice.compiled:
        gc.collect()  # the compiler's cyclic garbage, left while the collector was paused
        took = time.perf_counter() - notice.started
        print(f"compiled {what} in {took:.0f} s", file=notice.stream, flush=True)


def noticed(fn: Callable[..., _R], *args: object, what: str = "the compiled kernels") -> _R:
    """``fn(*args)`` as every call that may compile is made: within a
    :func:`compile_notice` of ``what`` and from a roomy frame
    (:func:`~uavform.engine.numba.room.roomy`)."""
    with compile_notice(what):
        return roomy(fn, *args)
