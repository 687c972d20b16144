"""Calibrate the values the paper does not state against its reported study.

The paper (cited in the README's "Citing") gives Table 1 but not the sample time Δt, the
regularisation distance d_min, the leader-speed law constants (λ_s, E_th, L), the detection
window (R_det, W_det), the single-file spacing O_L, the flight height or the obstacle layout.
This script searches those with ``scipy.optimize.differential_evolution`` — every candidate
of a generation is simulated in one vectorised :func:`uavform.simulate_batch` pass — and
scores each against the paper's Table 2, Fig. 5 and the settling described for Figs. 6–8
(see ``TARGETS``). Table 1 is never touched and nothing in the model changes.

Δt changes the step count, and one batch must share it, so Δt is searched over a small
discrete set (``--dt``, default 0.01 0.02 0.05 s): one independent differential evolution per
value, the best over all kept. The population is evaluated in one process, as one batch: on a
2-core machine a worker pool would gain nothing over the vectorised pass.

The search is deterministic for a given ``--seed``, ``--dt``, ``--maxiter``, ``--popsize``,
``--refine``, ``--chunk`` and ``--bound`` (the budget is counted in generations, never in
seconds). The built-in scenarios were written by

    python examples/calibrate.py --seed 3 --out src/uavform/scenarios/paper.toml \
        --env-out src/uavform/scenarios

in about 20 minutes on two shared cores (docs/reproduction.md has the details).

prints progress on stderr, then the best scenario as TOML on stdout (and to ``--out``);
``--env-out DIR`` also writes the two single-environment scenarios next to it.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import differential_evolution

import uavform
from uavform.config.scenario import Scenario, ScenarioError

Array = NDArray[np.float64]

DESCRIPTION = "Narrow passage, then separated obstacles (the paper's study)"
FLIGHT_HEIGHT = 20.0  # m; start height of the leader and height of every obstacle centre
ERROR_SCALE = 10.0  # L, m; only λ_s / L enters eq. (3), so L is fixed and λ_s searched


@dataclass(frozen=True)
class Param:
    """One searched value: name, bounds, unit, rounding step for the written scenario."""

    name: str
    lo: float
    hi: float
    unit: str
    step: float
    doc: str


#: The search space. Obstacle x positions are relative so that every layout is ordered:
#: narrow passage first, then the separated group (A left, B right, C either side).
SPACE: tuple[Param, ...] = (
    Param("d_min", 0.2, 5.0, "m", 0.01, "APF regularisation distance"),
    # Left free, the objective weakens eq. (3) until the leader never slows (E_th above the
    # largest centre error): it only stretches the windows and delays settling. The paper's
    # method has the leader slow at every switch, so E_th <= 3 m (the centre error peaks at
    # 5-7 m at a switch) and lambda_s >= 0.5 keep eq. (3) acting; see docs/reproduction.md.
    Param("lambda_s", 0.5, 4.0, "", 0.001, "λ_s, leader-speed sensitivity (L = 10 m)"),
    Param("error_threshold", 0.0, 3.0, "m", 0.01, "E_th, centre error before slowing"),
    Param("det_range", 40.0, 140.0, "m", 0.1, "R_det, detection range ahead"),
    Param("det_lateral", 0.0, 50.0, "m", 0.1, "W_det, lateral window to the surface"),
    Param("file_spacing", 9.0, 18.0, "m", 0.01, "O_L spacing between single-file slots"),
    Param("passage_x", 100.0, 220.0, "m", 0.1, "passage: forward position of both centres"),
    Param("passage_gap", 6.0, 25.0, "m", 0.01, "passage: route-to-surface half-gap"),
    Param("passage_r", 20.0, 60.0, "m", 0.01, "passage: radius of both spheres"),
    Param("a_dx", 60.0, 260.0, "m", 0.1, "sphere A (left): x ahead of the passage"),
    Param("a_y", 4.0, 45.0, "m", 0.1, "sphere A: lateral position (left > 0)"),
    Param("a_r", 3.0, 15.0, "m", 0.01, "sphere A: radius"),
    Param("b_dx", -40.0, 40.0, "m", 0.1, "sphere B (right): x relative to A"),
    Param("b_y", -45.0, -4.0, "m", 0.1, "sphere B: lateral position (right < 0)"),
    Param("b_r", 3.0, 15.0, "m", 0.01, "sphere B: radius"),
    Param("c_dx", 0.0, 150.0, "m", 0.1, "sphere C: x ahead of A"),
    Param("c_y", -45.0, 45.0, "m", 0.1, "sphere C: lateral position"),
    Param("c_r", 3.0, 15.0, "m", 0.01, "sphere C: radius"),
)
NAMES = tuple(p.name for p in SPACE)
BOUNDS = [(p.lo, p.hi) for p in SPACE]


# -- targets ----------------------------------------------------------------------------------
PAPER_WINDOWS = ((3.0, 6.0), (10.0, 12.0))  # s, Fig. 5
WINDOW_TOL = 1.0  # s


@dataclass(frozen=True)
class Target:
    """``metric`` must lie in ``[lo, hi]``; ``scale`` normalises a miss in the objective."""

    key: str
    metric: str
    lo: float
    hi: float
    scale: float
    pull: float | None = None  # paper value the objective pulls towards inside the band
    margin: float = 0.1  # fraction of the band's width the objective keeps clear of each edge


def _pct(value: float, frac: float) -> tuple[float, float]:
    return value * (1.0 - frac), value * (1.0 + frac)


TARGETS: tuple[Target, ...] = (
    Target("single_file_fraction", "single_file_fraction", 0.11, 0.19, 0.04, 0.15),
    Target("mean_control_accel", "mean_control_accel", *_pct(5.478, 0.25), 1.37, 5.478),
    Target("speed_min", "speed_min", *_pct(16.642, 0.25), 4.16, 16.642),
    # The model clips to v_max, so "equal to 40 m/s" may come out a few ulp above it.
    Target("speed_max", "speed_max", 38.0, 40.0 + 1e-9, 1.0, 40.0, margin=0.0),
    Target("initial_min_separation", "initial_min_separation", 21.2, 21.22, 0.01),
    Target("min_separation", "min_separation", 9.0, 12.0, 1.5, 10.114),
    Target("min_obstacle_clearance", "min_obstacle_clearance", 1e-9, 3.0, 1.5, 1.360),
    # Settling is kept 0.5 s clear of its bound, not 10 % of the band (1.6 s): every second of
    # margin here costs about a second of the second window (see docs/reproduction.md).
    Target("position_settle_time", "position_settle_time", 0.0, 16.0, 2.0, margin=0.5 / 16),
    Target("velocity_settle_time", "velocity_settle_time", 0.0, 20.0, 2.0, margin=0.5 / 20),
    Target("final_min_separation", "final_min_separation", 20.213, 22.213, 1.0),
)

PULL_WEIGHT = 0.02


def _value(m: dict[str, Any], key: str) -> float:
    v = m.get(key)
    return float("inf") if v is None else float(v)


def windows_ok(windows: Sequence[Sequence[float]]) -> bool:
    """Exactly two windows, every edge within ``WINDOW_TOL`` of Fig. 5."""
    if len(windows) != len(PAPER_WINDOWS):
        return False
    return all(
        abs(w[i] - p[i]) <= WINDOW_TOL
        for w, p in zip(windows, PAPER_WINDOWS, strict=True)
        for i in (0, 1)
    )


def check_targets(m: dict[str, Any]) -> dict[str, bool]:
    """Which targets a metrics dict meets (exact bands, no margin)."""
    out = {"single_file_windows": windows_ok(m["single_file_windows"])}
    for tg in TARGETS:
        v = _value(m, tg.metric)
        out[tg.key] = tg.lo <= v <= tg.hi
    return out


def score(m: dict[str, Any], t: Array, mode: NDArray[np.bool_], dt: float) -> float:
    """Penalty objective of one run: squared normalised band misses plus small pulls.

    Each band is shrunk by its ``margin`` (a fraction of its width) so that the result does not
    sit on an edge; a value inside adds nothing but a pull of weight ``PULL_WEIGHT`` towards
    the paper's value. The mode history adds the time (s) it
    disagrees with Fig. 5 — continuous in the parameters, unlike the window count — and, with
    exactly two windows, each edge's miss beyond 0.75 s.
    """
    total = 0.0
    target_mode = np.zeros(t.shape, dtype=bool)
    for on, off in PAPER_WINDOWS:
        target_mode |= (t >= on - 1e-9) & (t < off - 1e-9)
    mismatch = float(np.count_nonzero(mode != target_mode)) * dt
    total += (mismatch / 2.0) ** 2
    windows = m["single_file_windows"]
    if len(windows) == len(PAPER_WINDOWS):
        for w, p in zip(windows, PAPER_WINDOWS, strict=True):
            for i in (0, 1):
                miss = max(0.0, abs(w[i] - p[i]) - 0.75) / 0.25
                total += miss**2 + PULL_WEIGHT * (w[i] - p[i]) ** 2
    else:
        total += 4.0 * abs(len(windows) - len(PAPER_WINDOWS)) + 4.0
    for tg in TARGETS:
        v = min(_value(m, tg.metric), 1e6)
        width = tg.hi - tg.lo
        lo, hi = tg.lo + tg.margin * width, tg.hi - tg.margin * width
        miss = max(0.0, lo - v, v - hi) / tg.scale
        total += miss**2
        if tg.pull is not None:
            total += PULL_WEIGHT * ((v - tg.pull) / tg.scale) ** 2
    return total


# -- candidates -------------------------------------------------------------------------------
def candidate_overrides(x: Sequence[float], dt: float) -> dict[str, Any]:
    """The dotted-key overrides of the ``paper`` scenario for one parameter vector."""
    p = dict(zip(NAMES, (float(v) for v in x), strict=True))
    s = p["file_spacing"]
    z = FLIGHT_HEIGHT
    px, py = p["passage_x"], p["passage_gap"] + p["passage_r"]
    px, py = round(px, 6), round(py, 6)
    ax = round(px + p["a_dx"], 6)
    bx = round(ax + p["b_dx"], 6)
    cx = round(ax + p["c_dx"], 6)
    obstacles = [
        {"center": [px, py, z], "radius": p["passage_r"]},
        {"center": [px, -py, z], "radius": p["passage_r"]},
        {"center": [ax, p["a_y"], z], "radius": p["a_r"]},
        {"center": [bx, p["b_y"], z], "radius": p["b_r"]},
        {"center": [cx, p["c_y"], z], "radius": p["c_r"]},
    ]
    return {
        "simulation.dt": dt,
        "leader.start": [0.0, 0.0, z],
        "leader.lambda_s": p["lambda_s"],
        "leader.error_threshold": p["error_threshold"],
        "leader.error_scale": ERROR_SCALE,
        "formation.file_spacing": s,
        "detection.range": p["det_range"],
        "detection.lateral": p["det_lateral"],
        "control.d_min": p["d_min"],
        "obstacles": obstacles,
    }


def round_candidate(x: Sequence[float], bounds: Sequence[tuple[float, float]]) -> Array:
    """Round each value to its ``step`` (what the scenario file will hold), within bounds."""
    out = np.array([round(float(v) / p.step) * p.step for v, p in zip(x, SPACE, strict=True)])
    out = np.array([round(float(v), 6) for v in out])
    return np.clip(out, [b[0] for b in bounds], [b[1] for b in bounds])


def make_scenario(x: Sequence[float], dt: float, base: Scenario) -> Scenario:
    """The validated paper scenario for parameter vector ``x`` and sample time ``dt``."""
    return base.with_overrides(candidate_overrides(x, dt))


class Evaluator:
    """Scores populations in vectorised batches; remembers the best run seen."""

    def __init__(self, base: Scenario, dt: float, chunk: int):
        self.base, self.dt, self.chunk = base, dt, chunk
        self.evaluations = 0
        self.best: tuple[float, Array, dict[str, Any]] | None = None

    def metrics(self, xs: Array) -> list[tuple[float, dict[str, Any] | None]]:
        """``(score, metrics)`` of each row of ``xs`` ``(S, D)``; invalid layouts score 1e9."""
        scenarios: list[Scenario | None] = []
        for x in xs:
            try:
                scenarios.append(make_scenario(x, self.dt, self.base))
            except ScenarioError:
                scenarios.append(None)
        valid = [i for i, s in enumerate(scenarios) if s is not None]
        out: list[tuple[float, dict[str, Any] | None]] = [(1e9, None)] * len(xs)
        for start in range(0, len(valid), self.chunk):
            idx = valid[start : start + self.chunk]
            group = [scenarios[i] for i in idx]
            ok = [s for s in group if s is not None]
            runs = uavform.simulate_batch(ok, backend="numpy")
            for i, run in zip(idx, runs, strict=True):
                m = run.metrics()
                out[i] = (score(m, run.t, run.mode, self.dt), m)
        self.evaluations += len(xs)
        return out

    def __call__(self, xT: Array) -> Array:
        """``differential_evolution(vectorized=True)`` calls this with ``xT`` ``(D, S)``."""
        xs = np.atleast_2d(xT.T)
        res = self.metrics(xs)
        scores = np.array([s for s, _ in res])
        b = int(np.argmin(scores))
        if self.best is None or scores[b] < self.best[0]:
            m = res[b][1]
            self.best = (float(scores[b]), xs[b].copy(), m if m is not None else {})
        return scores


# -- the search -------------------------------------------------------------------------------
def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def search_dt(
    dt: float,
    base: Scenario,
    bounds: list[tuple[float, float]],
    args: argparse.Namespace,
    t_start: float,
) -> tuple[float, Array, dict[str, Any], int]:
    """One differential evolution at sample time ``dt``, then a seeded local refinement."""
    ev = Evaluator(base, dt, args.chunk)
    gen = [0]

    def progress(intermediate_result: Any) -> None:
        gen[0] += 1
        if gen[0] % args.report_every == 0 or gen[0] == args.maxiter:
            met = sum(check_targets(ev.best[2]).values()) if ev.best and ev.best[2] else 0
            log(
                f"  dt={dt:g} gen {gen[0]:4d}/{args.maxiter}  best {intermediate_result.fun:9.4f}"
                f"  targets met {met}/{len(TARGETS) + 1}  evals {ev.evaluations:6d}"
                f"  {time.perf_counter() - t_start:7.1f} s"
            )

    res = differential_evolution(
        ev,
        bounds,
        maxiter=args.maxiter,
        popsize=args.popsize,
        tol=0.0,
        mutation=(0.5, 1.0),
        recombination=0.7,
        rng=np.random.default_rng([args.seed, round(dt * 1e6)]),
        callback=progress,
        polish=False,
        init="latinhypercube",
        vectorized=True,
        updating="deferred",
    )
    best_x = np.asarray(res.x, dtype=np.float64)
    best_f = float(res.fun)
    # Local refinement: shrinking Gaussian clouds around the incumbent, one batch each.
    rng = np.random.default_rng([args.seed, round(dt * 1e6), 1])
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    span = hi - lo
    for r in range(args.refine):
        sigma = 0.05 * span * 0.7**r
        cloud = np.clip(best_x + rng.normal(size=(args.chunk, len(SPACE))) * sigma, lo, hi)
        scores = ev(cloud.T)
        b = int(np.argmin(scores))
        if scores[b] < best_f:
            best_f, best_x = float(scores[b]), cloud[b]
        log(f"  dt={dt:g} refine {r + 1}/{args.refine}  best {best_f:9.4f}")
    # The scenario file holds rounded values: score exactly what will be written.
    xr = round_candidate(best_x, bounds)
    ((fr, mr),) = ev.metrics(xr[None, :])
    assert mr is not None
    return fr, xr, mr, ev.evaluations


REFERENCE = {
    "source": "Paper, Table 2 and Fig. 5",
    "mean_control_accel": 5.478,
    "speed_min": 16.642,
    "speed_max": 40.0,
    "initial_min_separation": 21.213,
    "min_obstacle_clearance": 1.36,
    "min_separation": 10.114,
    "v_shape_fraction": 0.85,
    "single_file_fraction": 0.15,
    "single_file_windows": [[3.0, 6.0], [10.0, 12.0]],
}


def header(command: str, x: Array, dt: float, note: str) -> str:
    """The comment block at the top of each written scenario."""
    lines = [
        f"# {note}",
        "# Table 1 of the paper (N, duration, speeds, gains, d_obs, d_col, λ_f, O_V) is left at",
        "# its defaults. Every other value below was found by examples/calibrate.py:",
        f"#   {command}",
        "# See docs/reproduction.md for why each value was chosen and how well it reproduces",
        "# the paper. Searched values:",
        f"#   dt = {dt:g} s",
    ]
    lines += [
        f"#   {p.name} = {v:g}{' ' + p.unit if p.unit else ''}  ({p.doc})"
        for p, v in zip(SPACE, x, strict=True)
    ]
    return "\n".join(lines) + "\n"


def compact_toml(text: str) -> str:
    """``text`` with every multi-line array of ``tomli_w`` folded onto its key's line."""
    out: list[str] = []
    pending: list[str] = []
    depth = 0
    for line in text.splitlines():
        if pending:
            pending.append(line.strip())
            depth += line.count("[") - line.count("]")
            if depth == 0:
                joined = " ".join(pending).replace("[ ", "[").replace(", ]", "]")
                out.append(joined.replace(",]", "]"))
                pending = []
            continue
        if line.rstrip().endswith("= ["):
            pending, depth = [line.rstrip()], 1
            continue
        out.append(line)
    folded = "\n".join(out) + "\n"
    if tomllib.loads(folded) != tomllib.loads(text):
        raise AssertionError("folding arrays changed the TOML")  # pragma: no cover
    return folded


def environment(sc: Scenario, name: str, description: str, keep: slice) -> Scenario:
    """One environment of the calibrated layout alone (same non-layout parameters)."""
    return sc.model_copy(
        update={
            "name": name,
            "description": description,
            "obstacles": sc.obstacles[keep],
            "reference": None,
        }
    )


def table(m: dict[str, Any]) -> str:
    """Measured value, band and pass/fail of every target."""
    ok = check_targets(m)
    rows = [
        f"  {'single_file_windows':24s} {m['single_file_windows']!s:40s} "
        f"{'ok' if ok['single_file_windows'] else 'MISS'}"
    ]
    for tg in TARGETS:
        v = m.get(tg.metric)
        rows.append(
            f"  {tg.key:24s} {v!s:40s} [{tg.lo:g}, {tg.hi:g}] {'ok' if ok[tg.key] else 'MISS'}"
        )
    return "\n".join(rows)


def parse_bounds(items: Sequence[str]) -> list[tuple[float, float]]:
    """``SPACE``'s bounds with each ``NAME=LO:HI`` of ``items`` applied."""
    bounds = dict(zip(NAMES, BOUNDS, strict=True))
    for item in items:
        name, _, rng = item.partition("=")
        lo, _, hi = rng.partition(":")
        if name not in bounds:
            raise SystemExit(f"error: --bound {item}: unknown name (known: {', '.join(NAMES)})")
        try:
            bounds[name] = (float(lo), float(hi))
        except ValueError:
            raise SystemExit(f"error: --bound {item}: must look like NAME=LO:HI") from None
        if not bounds[name][0] < bounds[name][1]:
            raise SystemExit(f"error: --bound {item}: LO must be < HI")
    return [bounds[n] for n in NAMES]


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=3, help="seed of the whole search")
    ap.add_argument(
        "--dt",
        type=float,
        nargs="+",
        default=[0.01, 0.02, 0.05],
        help="sample times to search, s (one differential evolution each)",
    )
    ap.add_argument("--maxiter", type=int, default=100, help="generations per dt")
    ap.add_argument("--popsize", type=int, default=8, help="population = popsize × 18")
    ap.add_argument("--refine", type=int, default=6, help="local-refinement rounds")
    ap.add_argument("--chunk", type=int, default=128, help="scenarios per vectorised batch")
    ap.add_argument("--report-every", type=int, default=5, help="generations per progress line")
    ap.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="narrow one searched value's bounds (sensitivity studies); repeatable",
    )
    ap.add_argument("--out", type=Path, help="write the paper scenario TOML here too")
    ap.add_argument("--env-out", type=Path, help="write the two single-environment TOMLs here")
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    command = "python examples/calibrate.py " + " ".join(
        sys.argv[1:] if argv is None else list(argv)
    )
    bounds = parse_bounds(args.bound)
    # A fresh base, not the built-in file this script may overwrite: the search must not
    # depend on its own previous result.
    base = Scenario.model_validate({"name": "paper", "description": DESCRIPTION})
    t0 = time.perf_counter()
    results = []
    for dt in args.dt:
        log(f"searching dt = {dt:g} s ({args.maxiter} generations × {args.popsize * len(SPACE)})")
        f, x, m, n = search_dt(dt, base, bounds, args, t0)
        log(f"dt = {dt:g} s: score {f:.4f} after {n} evaluations\n{table(m)}")
        results.append((f, dt, x, m))
    f, dt, x, m = min(results, key=lambda r: r[0])
    wall = time.perf_counter() - t0
    log(f"best: dt = {dt:g} s, score {f:.4f}; search wall time {wall:.0f} s")
    log(table(m))

    sc = make_scenario(x, dt, base).model_copy(
        update={"reference": uavform.config.scenario.Reference(**REFERENCE)}
    )
    # Round-trip through TOML so the written file is exactly what is loaded.
    sc = sc.model_validate(sc.to_dict())
    paper = header(command, x, dt, "The paper's study: narrow passage, then separated obstacles.")
    paper += compact_toml(uavform.dump_scenario(sc))
    print(paper)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(paper, encoding="utf-8")
    if args.env_out:
        args.env_out.mkdir(parents=True, exist_ok=True)
        envs = (
            (
                "narrow-passage",
                "A pair of large obstacles flanking the route: V to file and back",
                slice(0, 2),
                "The narrow passage of the calibrated paper layout, alone.",
            ),
            (
                "separated-obstacles",
                "Separated smaller obstacles near the route, then the V again",
                slice(2, None),
                "The separated-obstacle group of the calibrated paper layout, alone.",
            ),
        )
        for name, desc, keep, note in envs:
            text = header(command, x, dt, note) + compact_toml(
                uavform.dump_scenario(environment(sc, name, desc, keep))
            )
            (args.env_out / f"{name}.toml").write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
