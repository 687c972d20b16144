"""Calls that may compile, made on a fresh, large piece of CPython's frame stack.

Contract: :func:`roomy` calls ``fn(*args, **kwargs)`` and returns what it returns, the same
as a plain call, but from a Python frame of about half a mebibyte, so that every frame
below it — numba's whole compilation, hundreds of frames deep — is pushed onto one block of
CPython's frame stack with room to spare.

Why: since Python 3.11 the interpreter keeps frames in blocks ("chunks") of 16 KiB, maps a
new block from the OS when a call does not fit in the current one and unmaps it as soon as
that call returns. A loop that calls one level deeper exactly at a block's edge maps and
unmaps a block on every turn; numba's inliner copies its IR with ``copy.deepcopy``, whose
recursion crosses such an edge about a million times while the compiled loop is built
(1.1 million ``mmap`` and as many ``munmap``: a quarter of the compile time, 9 s of system
time in 41 s measured). CPython 3.13 and 3.14 later keep one spare block per thread; 3.11
and 3.12 do not. A frame whose stack is declared large makes the interpreter map one block
of 1 MiB for it, and everything called below it fits in the rest of that block: no block
edge is crossed while numba compiles. The cost is one ``mmap`` and one ``munmap`` per call
(microseconds), so it is used where a call may compile: a whole run, a warm-up, the first
calls of a stepper.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ParamSpec, TypeVar

__all__ = ["STACK_SLOTS", "roomy"]

_P = ParamSpec("_P")
_R = TypeVar("_R")

#: The declared stack of :func:`roomy`'s frame, in slots of 8 bytes: 65,536 slots and the
#: interpreter's margin of 1,000 need 532 KiB, so its block is 1 MiB (16 KiB doubled until
#: it fits) and about 490 KiB of it are left for the frames below.
STACK_SLOTS = 65_536


def _call(fn: Callable[_P, _R], *args: _P.args, **kwargs: _P.kwargs) -> _R:
    """``fn(*args, **kwargs)`` (its frame is given a large stack below)."""
    return fn(*args, **kwargs)


_call.__code__ = _call.__code__.replace(co_stacksize=STACK_SLOTS)


def roomy(fn: Callable[_P, _R], *args: _P.args, **kwargs: _P.kwargs) -> _R:
    """``fn(*args, **kwargs)``, called from a frame with room below it for a whole numba
    compilation (see the module docstring); the same result, exceptions included."""
    return _call(fn, *args, **kwargs)
