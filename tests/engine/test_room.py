"""The roomy call of uavform.engine.numba.room: the same result as a plain call, from a frame
whose stack is large enough to hold a numba compilation below it."""

import sys

import pytest

from uavform.engine.numba import room


def _depth(n: int) -> int:
    return 0 if n == 0 else 1 + _depth(n - 1)


def test_roomy_returns_what_the_call_returns() -> None:
    assert room.roomy(divmod, 17, 5) == (3, 2)
    assert room.roomy(sorted, [3, 1, 2], reverse=True) == [3, 2, 1]
    assert room.roomy(_depth, 300) == 300  # deep calls below it


def test_roomy_passes_exceptions_on() -> None:
    with pytest.raises(ZeroDivisionError):
        room.roomy(divmod, 1, 0)


def test_the_frame_declares_its_large_stack() -> None:
    seen = []

    def look() -> None:
        seen.append(sys._getframe(1).f_code.co_stacksize)

    room.roomy(look)
    assert seen == [room.STACK_SLOTS]
    # 8-byte slots and the interpreter's margin of 1,000 need more than half of 1 MiB, so
    # the interpreter gives the frame a block of its own with room left below it
    assert 8 * (room.STACK_SLOTS + 1000) > 2**19
