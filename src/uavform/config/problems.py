"""Problems found by the rules between fields, raised together.

Contract: a :data:`Problem` names the field, the rule broken and every field the rule reads;
:class:`CrossFieldError` carries them out of a validator, and
:mod:`uavform.config.errors` turns them into ``error:`` lines. Nothing else lives here, so
that every section may raise it.
"""

from __future__ import annotations

__all__ = ["CrossFieldError", "Problem"]

#: A cross-field problem: the field to name, the rule broken, and every field the rule reads.
Problem = tuple[str, str, tuple[str, ...]]


class CrossFieldError(ValueError):
    """Raised by a validator (the rules between sections, or a section's own) with every
    problem it found."""

    def __init__(self, problems: list[Problem]):
        super().__init__("; ".join(f"{f}: {r}" for f, r, _ in problems))
        self.problems = problems
