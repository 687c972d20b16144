"""Figures of a sweep report: distributions of a measure, success rates per grid point.

Contract: each function builds and returns a fresh :class:`matplotlib.figure.Figure` (no
pyplot, nothing shown); the caller saves it. Values are SI, as in ``metrics.json``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

__all__ = ["MAX_ECDF_GROUPS", "distribution_figure", "success_figure"]

#: More grid points than this are drawn as one pooled ECDF (the curves would be unreadable).
MAX_ECDF_GROUPS = 10

Array = NDArray[np.float64]


def distribution_figure(
    groups: Mapping[str, Sequence[float]],
    *,
    title: str,
    unit: str,
    threshold: float | None = None,
    threshold_label: str = "",
) -> Figure:
    """Histogram of every value (left) and ECDF per group (right), with a threshold line.

    ``groups`` maps a label (a grid point) to its values; with one group or more than
    :data:`MAX_ECDF_GROUPS` the ECDF is pooled.
    """
    fig = Figure(figsize=(10.0, 3.8), layout="constrained")
    ax_hist, ax_ecdf = fig.subplots(1, 2)
    pooled = np.concatenate(
        [np.asarray(v, dtype=np.float64) for v in groups.values()] or [np.zeros(0)]
    )
    pooled = pooled[np.isfinite(pooled)]
    ax_hist.hist(pooled, bins=min(40, max(5, int(np.sqrt(max(len(pooled), 1))))),
                 color="#4c72b0", edgecolor="white")  # fmt: skip
    ax_hist.set_xlabel(f"{title} [{unit}]")
    ax_hist.set_ylabel("runs")
    ax_hist.set_title(f"histogram, {len(pooled)} runs")
    curves = groups if 1 < len(groups) <= MAX_ECDF_GROUPS else {"all runs": pooled}
    for label, values in curves.items():
        x = np.sort(np.asarray(values, dtype=np.float64))
        x = x[np.isfinite(x)]
        if len(x):
            y = np.arange(1, len(x) + 1) / len(x)
            ax_ecdf.step(x, y, where="post", label=label, linewidth=1.4)
    ax_ecdf.set_xlabel(f"{title} [{unit}]")
    ax_ecdf.set_ylabel("fraction of runs ≤ x")
    ax_ecdf.set_ylim(0.0, 1.02)
    ax_ecdf.set_title("empirical CDF")
    for ax in (ax_hist, ax_ecdf):
        ax.grid(alpha=0.3)
        if threshold is not None:
            ax.axvline(threshold, color="#c44e52", linestyle="--", linewidth=1.2,
                       label=threshold_label or None)  # fmt: skip
    if len(curves) > 1 or threshold_label:
        ax_ecdf.legend(fontsize=7, loc="lower right")
    return fig


def success_figure(
    labels: Sequence[str],
    rates: Mapping[str, Sequence[tuple[float, float, float]]],
) -> Figure:
    """Success rate per grid point (one row each, first on top) with its Wilson 95 %
    interval, one marker per criterion.

    ``rates`` maps a criterion to ``(rate, low, high)`` per label, fractions in ``[0, 1]``.
    """
    n = len(labels)
    fig = Figure(figsize=(8.0, 1.2 + 0.32 * n * max(1.0, len(rates) / 3)), layout="constrained")
    ax = fig.subplots()
    y = np.arange(n, dtype=np.float64)
    height = 0.8 / max(len(rates), 1)
    for j, (criterion, values) in enumerate(rates.items()):
        arr = np.asarray(values, dtype=np.float64).reshape(-1, 3)
        ys = y - 0.4 + height * (j + 0.5)
        err = np.vstack((arr[:, 0] - arr[:, 1], arr[:, 2] - arr[:, 0]))
        ax.errorbar(100 * arr[:, 0], ys, xerr=100 * err, fmt="o", markersize=4, capsize=2,
                    linewidth=1.0, label=criterion)  # fmt: skip
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_ylim(n - 0.5, -0.5)
    ax.set_xlabel("success rate [%], with Wilson 95 % interval")
    ax.set_xlim(-2.0, 102.0)
    ax.grid(axis="x", alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside upper center",
               ncols=max(1, len(rates)), fontsize=8)  # fmt: skip
    return fig
