"""Force learning on arms nobody tuned for: ``python benchmarks/force_learning.py ROBOT PLANT LAW``.

One run of LAW on ROBOT over PLANT (``surface`` or ``wall``, the spec from :data:`SPECS`),
model error 0.2, default gains, 10 trials (``--trials``), supervised or not
(``--supervise on|off``): the RMS force error of every trial (over the law's force mask),
the mean |f - f_d| and the RMS position error. Prints one JSON line (``--out`` also writes
it); readings in docs/readings.md (replearn.controllers.adapters.force).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import numpy as np

import replearn
from replearn.core.trial import Trial
from replearn.runs.history import History

#: the surface and the wall of each arm (reachable near its reference posture), N.
SPECS: dict[str, dict[str, dict[str, object]]] = {
    "slide_arm": {
        "surface": {"constraint": "plane:z=0.30", "force": 10.0},
        "wall": {"wall": "x>0.45", "force": 10.0},
    },
    "z1": {
        "surface": {"constraint": "plane:z=0.15", "force": 10.0},
        "wall": {"wall": "z<0.25", "force": 10.0},
    },
    "kinova": {
        "surface": {"constraint": "plane:z=0.30", "force": 10.0},
        "wall": {"wall": "z<0.3", "force": 10.0},
    },
    "ur5": {
        "surface": {"constraint": "plane:z=0.30", "force": 10.0},
        "wall": {"wall": "x>0.7", "force": 10.0},
    },
}


def rms_force_error(trial: Trial) -> float:
    """sqrt(mean (f - f_d)^2) over the law's force mask and the force's axes, N."""
    assert trial.force is not None and trial.force_desired is not None
    ef = trial.force - trial.force_desired
    mask = trial.record.force_mask
    if mask is not None:
        ef = ef[mask]
    return float(np.sqrt(np.mean(ef**2))) if ef.size else 0.0


def measure(robot: str, plant: str, law: str, trials: int, supervise: bool) -> dict[str, object]:
    """One run: per trial the RMS and mean force error (N), the RMS error (rad)."""
    rms_f: list[float] = []

    def on_trial(history: History) -> None:
        rms_f.append(rms_force_error(history.trials[-1]))

    name = robot
    if robot == "slide_arm":
        name = str(Path(__file__).resolve().parents[1] / "tests" / "data" / "slide_arm.urdf")
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        h = replearn.run(
            name, controller=law, trials=trials, model_error=0.2, supervise=supervise,
            on_trial=on_trial, **SPECS[robot][plant],
        )  # fmt: skip
    wall_s = time.perf_counter() - start
    mean_f = [float(x) for x in h.series("mean_abs_force_error")]
    return {
        "robot": robot, "plant": plant, "law": law, "supervise": supervise,
        "spec": SPECS[robot][plant], "trials": len(rms_f), "wall_s": round(wall_s, 1),
        "rms_force": rms_f, "mean_force": mean_f,
        "rms_error": [float(x) for x in h.series("rms_error")],
        "first": rms_f[0], "min": min(rms_f), "last": rms_f[-1],
        "later_above_first": any(f > rms_f[0] for f in rms_f[1:]),
        "last_above_first": rms_f[-1] > rms_f[0],
        "warnings": sorted({str(w.message).splitlines()[0][:160] for w in caught}),
    }  # fmt: skip


def main() -> None:
    """Parse the command line, measure, print (and write) the JSON line."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robot")
    p.add_argument("plant", choices=("surface", "wall"))
    p.add_argument("law")
    p.add_argument("--trials", type=int, default=10)
    p.add_argument("--supervise", choices=("on", "off"), default="on")
    p.add_argument("--out", type=Path)
    a = p.parse_args()
    out = measure(a.robot, a.plant, a.law, a.trials, a.supervise == "on")
    line = json.dumps(out)
    print(line, flush=True)
    if a.out is not None:
        a.out.write_text(line + "\n")


if __name__ == "__main__":
    main()
