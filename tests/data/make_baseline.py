"""Write tests/data/baseline_hashes.json: sha256 of the numpy-path arrays of every built-in
scenario (paper whole, swarm its first 1 s, the others their first 4 s), as computed by the
engine *before* the controller variants existed. Run once from a checkout of that commit
(49cdf5c):

    PYTHONPATH=src python tests/data/make_baseline.py

tests/test_variants_default.py checks that a run with every [controller] option off still
gives exactly these arrays.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import numpy as np

import uavform

ARRAYS = ("position", "velocity", "command", "offset", "leader_position", "mode", "centre_error")
DURATION = {"swarm": 1.0, "paper": 32.0}


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def main() -> None:
    out: dict[str, object] = {
        "commit": subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip(),
        "numpy": np.__version__,
        "scenarios": {},
    }
    for name in uavform.builtin_scenarios():
        duration = DURATION.get(name, 4.0)
        sc = uavform.load_scenario(name, {"simulation.duration": duration})
        run = uavform.simulate(sc, backend="numpy")
        out["scenarios"][name] = {  # type: ignore[index]
            "duration": duration,
            **{key: digest(getattr(run, key)) for key in ARRAYS},
        }
    path = Path(__file__).with_name("baseline_hashes.json")
    path.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
