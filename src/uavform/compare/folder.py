"""The comparison folder: ``comparison.json``, ``comparison.md`` and ``figures/``, written
complete or not at all.

Contract: :func:`check_compare_folder` refuses a path that holds anything but an earlier
comparison; :func:`write_compare_folder` writes the three into a temporary folder and moves
them into place together.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from uavform.compare.markdown import comparison_markdown
from uavform.compare.variants import COMPARE_ENTRIES, CompareFolderError, VariantResult

__all__ = ["check_compare_folder", "write_compare_folder"]


def check_compare_folder(path: Path) -> None:
    """Raise :class:`CompareFolderError` unless a comparison may be written at ``path``: a
    path that does not exist, or a folder holding nothing but :data:`COMPARE_ENTRIES` (an
    earlier or interrupted comparison)."""
    if path.exists() and not path.is_dir():
        raise CompareFolderError(f"{path}: exists and is not a folder")
    if path.is_dir() and not {p.name for p in path.iterdir()} <= COMPARE_ENTRIES:
        raise CompareFolderError(
            f"{path}: exists and is not a uavform comparison; refusing to write into it "
            "(choose --out)"
        )


def write_compare_folder(
    folder: Path,
    data: Mapping[str, Any],
    results: Sequence[VariantResult],
    *,
    figures: bool = True,
    sweep_figure: Callable[[Path], None] | None = None,
) -> Path:
    """Write ``comparison.json``, ``comparison.md`` and ``figures/`` into ``folder``.

    The three are written into a temporary folder first and moved into place together, so an
    earlier comparison is replaced only once the new one is complete; other files in
    ``folder`` (a sweep's databases) are kept. ``sweep_figure(figures_dir)`` draws the sweep's
    figure. Returns ``folder``.
    """
    check_compare_folder(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".compare-", dir=folder))
    try:
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
        (tmp / "comparison.json").write_text(text, encoding="utf-8")
        (tmp / "comparison.md").write_text(comparison_markdown(data), encoding="utf-8")
        if figures:
            from uavform.compare.figures import save_compare_figures  # matplotlib: when drawn

            (tmp / "figures").mkdir()
            save_compare_figures(results, tmp / "figures")
            if sweep_figure is not None:
                sweep_figure(tmp / "figures")
            old = folder / "figures"
            if old.exists():
                shutil.rmtree(old)
            os.replace(tmp / "figures", old)
        for name in ("comparison.md", "comparison.json"):  # the marker file last
            os.replace(tmp / name, folder / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder
