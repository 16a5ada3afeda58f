"""Every law over every plant: ``python benchmarks/plant_matrix.py ROBOT [TRIALS] [S] [LAWS]``.

For each law and each plant (rigid; ``--flexible 1e4,0.1``; ``--constraint plane:z=0.30
--force 10``; ``--wall x>0.7 --force 10``), model error 0.2, default gains: the RMS link
position error of the last trial over the first's, and on a surface the mean |f - f_d| of
the last trial over the first's. A refused cell prints its reason; a run that diverges
says so. The laws run as given (``supervise=False``). One line per cell, as it is measured.
"""

from __future__ import annotations

import sys
import time
import warnings

import replearn
from replearn.controllers import controller_classes
from replearn.errors import ReplearnError

PLANTS = {
    "rigid": {},
    "flexible": {"flexible": "1e4,0.1"},
    "constraint": {"constraint": "plane:z=0.30", "force": 10.0},
    "wall": {"wall": "x>0.7", "force": 10.0},
}


def measure(robot: str, law: str, plant: str, trials: int, duration: float | None) -> str:
    """One cell: 'e1 -> eN (ratio)', with the force figures on a surface."""
    try:
        h = replearn.run(
            robot, controller=law, trials=trials, model_error=0.2, duration=duration,
            supervise=False, **PLANTS[plant],
        )  # fmt: skip
    except ReplearnError as exc:
        return f"no: {str(exc).splitlines()[0][:110]}"
    first, last = h.trials[0].metrics(), h.trials[-1].metrics()
    e1, en = first["rms_error"], last["rms_error"]
    out = f"{e1:.3g} -> {en:.3g} rad ({en / e1:.1%})"
    if "mean_abs_force_error" in first:
        f1, fn = first["mean_abs_force_error"], last["mean_abs_force_error"]
        out += f"; force {f1:.3g} -> {fn:.3g} N ({fn / f1:.1%})"
    return out


def main() -> None:
    robot = sys.argv[1] if len(sys.argv) > 1 else "panda"
    trials = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    duration = float(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[3] else None
    laws = sys.argv[4].split(",") if len(sys.argv) > 4 else list(controller_classes())
    warnings.simplefilter("ignore")
    for law in laws:
        for plant in PLANTS:
            t = time.time()
            text = measure(robot, law, plant, trials, duration)
            print(f"{law:<22}{plant:<12}{text}  [{time.time() - t:.0f} s]", flush=True)


if __name__ == "__main__":
    main()
