"""What produced a run: the uavform version, the source revision, the backend, the controller.

Contract: :func:`run_provenance` returns the JSON-ready dict that ``metrics.json`` holds under
``provenance`` and each sweep row in its own columns. The source revision is looked up with
``git`` once per process and is ``None`` whenever it cannot be known (no git, not a checkout);
nothing here ever raises because git is missing or fails.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path
from typing import Any

__all__ = ["PAPER_CONTROLLER", "PROVENANCE_KEYS", "run_provenance", "source_revision"]

#: The name of the paper's controller (docs/model.md) in provenance; its safety filter and
#: command limit show as wrappers (``limit(cbf(paper))``), every option in the resolved scenario.
PAPER_CONTROLLER = "paper"

#: The keys of :func:`run_provenance`, in order.
PROVENANCE_KEYS = (
    "uavform_version",
    "source_revision",
    "backend",
    "controller",
    "controller_source",
)

#: Seconds a git call may take before the revision is given up as unknown.
_GIT_TIMEOUT = 5.0


def _git(package: Path, *args: str) -> str | None:
    """Stdout of ``git args`` run in ``package``, or ``None`` when git fails or is absent."""
    try:
        done = subprocess.run(
            ["git", *args],
            cwd=package,
            capture_output=True,
            text=True,
            timeout=_GIT_TIMEOUT,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


@functools.cache
def source_revision() -> str | None:
    """``git rev-parse --short HEAD`` of the checkout this package is imported from, with
    ``-dirty`` when files of the package differ from it; ``None`` when the package is not
    tracked by git (an installed copy) or git is unavailable. Cached for the process."""
    package = Path(__file__).resolve().parent
    # an installed copy may sit inside some unrelated repository: the package must be tracked
    if _git(package, "ls-files", "--error-unmatch", "--", "__init__.py") is None:
        return None
    head = _git(package, "rev-parse", "--short", "HEAD")
    if head is None or not head.strip():
        return None
    status = _git(package, "status", "--porcelain", "--", ".")
    return head.strip() + ("-dirty" if status is None or status.strip() else "")


def run_provenance(
    backend: str | None, controller: str | None, controller_source: str | None = None
) -> dict[str, Any]:
    """The provenance of a run: ``uavform_version``, ``source_revision`` (or ``None``),
    ``backend`` that actually computed it (``"numpy"`` or ``"numba"``; ``None`` if it never
    ran), ``controller`` name and ``controller_source``: 16 hex digits of the sha256 of the
    file a controller of the user's was loaded from (``--controller``; ``None`` for the
    built-in one or a controller made in Python)."""
    from uavform import __version__

    return {
        "uavform_version": __version__,
        "source_revision": source_revision(),
        "backend": backend,
        "controller": controller,
        "controller_source": controller_source,
    }
