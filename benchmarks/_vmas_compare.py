"""Our vector environment beside VMAS ``env.step`` on the same workload (benchmarks/README.md,
"VMAS side by side").

This side runs in the project's interpreter: it turns the loaded ``paper`` scenario and the
environment's options into the numbers :mod:`_vmas` flies (:func:`workload_spec`), finds an
interpreter where ``vmas`` and ``torch`` import (:func:`find_vmas_python`), runs ``_vmas.py``
there in fresh processes (one per torch thread count, and one per equivalence flight) and
reads their JSON lines. :func:`equivalence` flies our vector environment and VMAS from the same
start for the same samples and gives the largest position difference. Nothing here imports
torch or vmas.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import uavform
from uavform.envs.config import EnvConfig, env_config

HERE = Path(__file__).resolve().parent
CHILD = HERE / "_vmas.py"

#: Where the VMAS interpreter is named, after ``--vmas-python``.
ENV_VAR = "UAVFORM_VMAS_PYTHON"

#: How to make one (printed when none is found).
SETUP = (f"python -m venv ../vmas-venv && ../vmas-venv/bin/pip install torch==2.13.0 && "
         f"../vmas-venv/bin/pip install vmas==1.5.2, then --vmas-python "
         f"../vmas-venv/bin/python or {ENV_VAR}=../vmas-venv/bin/python")  # fmt: skip

#: torch thread counts timed.
THREADS = (1, 2)


@dataclass(frozen=True)
class Found:
    """The interpreter that runs :mod:`_vmas` (``None``: none found) and how it was found."""

    python: str | None
    how: str


def find_vmas_python(given: str | None) -> Found:
    """``given`` (``--vmas-python``), else ``$UAVFORM_VMAS_PYTHON``, else this interpreter
    when ``vmas`` and ``torch`` import in it."""
    if given:
        return Found(given, "--vmas-python")
    env = os.environ.get(ENV_VAR)
    if env:
        return Found(env, f"${ENV_VAR}")
    if importlib.util.find_spec("vmas") and importlib.util.find_spec("torch"):
        return Found(sys.executable, "this interpreter")
    return Found(None, f"no --vmas-python, no ${ENV_VAR}, and vmas/torch do not import here")


def planar(sc: uavform.Scenario) -> str | None:
    """Why ``sc`` is not a 2-D flight at constant height (``None``: it is one)."""
    z = sc.leader.start[2]
    if sc.leader.route is not None:
        return "a route"
    if sc.leader.heading[2] != 0.0:
        return "a climbing heading"
    if any(o[2] != 0.0 for o in (*sc.formation.v_shape, *sc.formation.single_file)):
        return "offsets with an up component"
    for ob in sc.obstacles:
        if ob.shape != "sphere" or ob.center[2] != z or any(ob.velocity):
            return "an obstacle that is not a resting sphere centred at the flight height"
    return None


def workload_spec(sc: uavform.Scenario, cfg: EnvConfig) -> dict[str, Any]:
    """The numbers :class:`_vmas.FormationScenario` flies: ``sc``'s model in its flight plane
    and the environment's observation and reward options of ``cfg``."""
    why = planar(sc)
    if why is not None:
        raise ValueError(f"{sc.name} is not planar ({why}): the VMAS scenario is 2-D")
    lead, form, det, ctl = sc.leader, sc.formation, sc.detection, sc.control
    w = cfg.weights
    floor = cfg.separation_floor if cfg.separation_floor is not None else ctl.d_col / 4.0
    return {
        "dt": sc.simulation.dt, "steps": sc.steps, "count": form.count,
        "heading": list(lead.heading[:2]), "start": list(lead.start[:2]),
        "v_ref": lead.speed_ref, "lambda_s": lead.lambda_s, "e_th": lead.error_threshold,
        "e_scale": lead.error_scale, "smoothing": form.smoothing,
        "v_shape": [list(o[:2]) for o in form.v_shape],
        "single_file": [list(o[:2]) for o in form.single_file],
        "det_range": det.range, "det_lateral": det.lateral,
        "kp": ctl.kp, "kv": ctl.kv, "k_obs": ctl.k_obs, "d_obs": ctl.d_obs, "d_min": ctl.d_min,
        "k_col": ctl.k_col, "d_col": ctl.d_col, "v_min": ctl.speed_min, "v_max": ctl.speed_max,
        "obstacles": [[ob.center[0], ob.center[1], ob.radius] for ob in sc.obstacles],
        "action_scale": cfg.action_scale, "reach": cfg.features.reach,
        "n_obstacles": cfg.features.obstacles, "n_neighbours": cfg.features.neighbours,
        "clearance_margin": cfg.clearance_margin, "separation_floor": floor,
        "weights": {k: getattr(w, k) for k in ("progress", "tracking", "separation", "clearance",
                                                "effort", "failure")},
    }  # fmt: skip


def run_child(python: str, args: list[str], threads: int) -> dict[str, Any]:
    """``python _vmas.py ARGS`` with ``threads`` torch/OpenMP threads; its JSON line."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    env.pop("PYTHONPATH", None)  # the VMAS venv needs nothing of ours
    done = subprocess.run([python, str(CHILD), *args, "--threads", str(threads)],
                          capture_output=True, text=True, env=env, check=False)  # fmt: skip
    if done.returncode != 0:
        raise RuntimeError(f"_vmas.py {args[0]} failed: {done.stderr.strip()[-400:]}")
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def vmas_rates(python: str, spec_file: Path, samples: int, repeats: int, sizes: tuple[int, ...]
               ) -> dict[int, dict[str, Any]]:  # fmt: skip
    """Thread count → the child's answer (``rates`` per size), each in a fresh process."""
    out = {}
    for threads in THREADS:
        out[threads] = run_child(python, ["time", "--spec", str(spec_file), "--sizes",
                                          ",".join(map(str, sizes)), "--samples", str(samples),
                                          "--repeats", str(repeats)], threads)  # fmt: skip
    return out


def fly_ours(sc: uavform.Scenario, steps: int) -> tuple[np.ndarray, float, int]:
    """Our vector environment, one member, ``steps`` zero actions from ``reset(seed=0)``:
    positions ``(steps + 1, N, 3)``, the largest |z − z₀| and the single-file samples."""
    from uavform.envs import FormationVectorEnv

    vec = FormationVectorEnv(1, sc)
    n = sc.formation.count
    zero = np.zeros((1, n, 3), dtype=np.float32)
    vec.reset(seed=0)
    ep = vec.episodes
    track = [ep.p[0].copy()]
    single = int(ep.sample.mode[0])
    for _ in range(steps):
        vec.step(zero)
        track.append(ep.p[0].copy())
        single += int(ep.sample.mode[0])
    p = np.array(track)
    return p, float(np.abs(p[..., 2] - sc.leader.start[2]).max()), single


@dataclass(frozen=True)
class Equivalence:
    """Our positions against VMAS's (dtype ``dtype``) over ``steps`` steps: the largest
    horizontal difference, m, over every sample and UAV, and when it is first over 1 mm."""

    dtype: str
    steps: int
    max_diff: float
    final_diff: float
    first_mm: float | None  # s; None: never
    ours_single: int
    vmas_single: int
    z_drift: float
    terminated_at: int | None


def equivalence(python: str, sc: uavform.Scenario, spec_file: Path, tmp: Path,
                dtype: str) -> Equivalence:  # fmt: skip
    """Fly ``sc`` (every sample of it) in both and compare (see :class:`Equivalence`)."""
    steps = sc.steps
    ours, z_drift, single = fly_ours(sc, steps)
    out = tmp / f"vmas-{dtype}.npy"
    r = run_child(python, ["fly", "--spec", str(spec_file), "--steps", str(steps),
                           "--dtype", dtype, "--out", str(out)], 1)  # fmt: skip
    theirs = np.load(out)
    diff = np.linalg.norm(ours[..., :2] - theirs, axis=-1).max(axis=1)  # per sample
    over = np.flatnonzero(diff > 1e-3)
    return Equivalence(dtype, steps, float(diff.max()), float(diff[-1]),
                       None if over.size == 0 else float(over[0] * sc.simulation.dt),
                       single, int(r["single_file_samples"]), z_drift,
                       r["terminated_at"])  # fmt: skip


def setup_for(quick: bool) -> tuple[uavform.Scenario, uavform.Scenario, EnvConfig, int, int]:
    """The timed scenario (``paper`` over ``samples · dt``, as ``_envs.py``), the equivalence
    flight's (the whole ``paper``; 8 s with ``quick``), the environment's options, samples
    and repeats."""
    samples = 50 if quick else 200
    repeats = 1 if quick else 3
    timed = uavform.load_scenario("paper", {"simulation.duration": samples * 0.01})
    flight = uavform.load_scenario("paper", {"simulation.duration": 8.0} if quick else None)
    return timed, flight, env_config(timed), samples, repeats


#: The targets, ours ÷ VMAS in env-steps/s, by size.
TARGETS = {1024: 4.0, 64: 2.0}


def vmas_part(measured: Callable[[], dict[int, tuple[float, float]]], given: str | None,
              quick: bool, tmp: Path) -> list[dict[str, Any]]:  # fmt: skip
    """The rows of the ``vmas`` part, as keyword arguments of ``run.Row``: the equivalence
    flights, VMAS ``env.step`` at every size on 1 and 2 torch threads, and ours ÷ VMAS (the
    faster VMAS figure) against :data:`TARGETS`; ``measured()`` gives size → (our
    env-steps/s, the load when measured) from the ``envs`` part of the same run (called only
    once a VMAS interpreter is found)."""
    found = find_vmas_python(given)
    if found.python is None:
        return [{"section": "vmas", "measure": "VMAS env.step", "backend": "", "value": None,
                 "unit": "", "result": "n/a",
                 "note": f"not measured: {found.how}. Set up: {SETUP}"}]  # fmt: skip
    ours = measured()
    timed, flight, cfg, samples, repeats = setup_for(quick)
    rows: list[dict[str, Any]] = []
    flight_spec = tmp / "vmas-flight.json"
    flight_spec.write_text(json.dumps(workload_spec(flight, env_config(flight))))
    for dtype in ("float64", "float32"):
        q = equivalence(found.python, flight, flight_spec, tmp, dtype)
        exact = dtype == "float64"
        first = "never" if q.first_mm is None else f"from t = {q.first_mm:.2f} s"
        rows.append({
            "section": "vmas", "measure": f"max |Δp| vector env vs VMAS {dtype}, "
            f"{q.steps * flight.simulation.dt:g} s", "backend": "vmas", "value": q.max_diff,
            "unit": "m", "target": "≤ 1e-9" if exact else "",
            "result": ("pass" if q.max_diff <= 1e-9 else "miss") if exact else "",
            "note": f"{q.steps} steps from the same start, zero actions; final {q.final_diff:.1e}"
            f" m; > 1 mm {first}; single-file samples {q.ours_single} ours, {q.vmas_single} "
            f"VMAS; ours |z − z0| ≤ {q.z_drift:g} m; VMAS terminated: {q.terminated_at}",
            "extra": q.__dict__})  # fmt: skip
    spec_file = tmp / "vmas-timed.json"
    spec_file.write_text(json.dumps(workload_spec(timed, cfg)))
    sizes = tuple(sorted(ours)) or (1, 64, 1024)
    answers = vmas_rates(found.python, spec_file, samples, repeats, sizes)
    best: dict[int, tuple[float, int, float]] = {}
    for threads, a in answers.items():
        for r in a["rates"]:
            rows.append({
                "section": "vmas", "measure": f"VMAS env.step B={r['size']}, {threads} thread"
                + ("s" if threads > 1 else ""), "backend": f"torch {a['torch']}",
                "value": r["rate"], "unit": "env-steps/s", "load1": r["load1"],
                "note": f"{r['rate'] * timed.formation.count:,.0f} agent-steps/s; "
                f"{r['seconds']:.3g} s for reset + {r['steps']} steps; vmas {a['vmas']}, "
                f"found by {found.how}", "extra": {**r, "threads": threads}})  # fmt: skip
            if r["size"] not in best or r["rate"] > best[r["size"]][0]:
                best[r["size"]] = (r["rate"], threads, r["load1"])
    for size in sizes:
        if size not in ours or size not in best:
            continue
        (rate, load), (theirs, threads, their_load) = ours[size], best[size]
        ratio = rate / theirs
        need = TARGETS.get(size)
        rows.append({
            "section": "vmas", "measure": f"vector env ÷ VMAS env.step, B={size}",
            "backend": "numba/torch", "value": ratio, "unit": "×",
            "load1": max(load, their_load),
            "target": "" if need is None else f"≥ {need:g}×",
            "result": "" if need is None else ("pass" if ratio >= need else "miss"),
            "note": f"ours {rate:,.0f} env-steps/s (load {load:.1f}) ÷ VMAS {theirs:,.0f} "
            f"({threads} thread{'s' if threads > 1 else ''}, the faster; load "
            f"{their_load:.1f})", "extra": {"target": need, "threads": threads}})  # fmt: skip
    return rows
