"""Cost of norm-optimal's update, part by part, against a trial, beside pd-feedforward.

Three trials at dt = 1 ms with RK4 on the thesis two-link arm
(two_link_ch4, 2 s) and the Panda (2 s), the true robot the URDF's and the law's model the
nominal one with 20 % error (``robot.nominal(0.2)``, as ``replearn run`` by default), the law
at its defaults. Each repeat runs trials 1..3 of norm-optimal (updates 1 and 2 between them)
and then trials 1..3 of pd-feedforward, interleaved so that the machine's load hits both alike.
The update's time is split into its parts by wrapping the functions it calls (time spent in a
part nested in another counts for the inner one): the fit to the trial (``identify``), the
linearisation (the Jacobians of the steps), the Riccati recursion and its solves, the model's
own trials (simulation), and the rest. Printed: the median of ``--repeat`` of each, in ms,
and the ratios update / trial and norm-optimal per trial (trial + update) / pd-feedforward per
trial. ``--clock cpu`` (the default) counts this process's CPU time, all its threads (on a
shared machine what the work costs, not how long the scheduler kept it waiting); ``wall``
the elapsed time.

    PYTHONPATH=$PWD python benchmarks/bench_norm_optimal.py [--repeat 3] [--robots panda]
        [--clock cpu|wall]
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

import replearn.analysis.solvers as solvers
import replearn.analysis.trial_model as trial_model
import replearn.controllers.norm_optimal as norm_optimal
from replearn.controllers.base import Controller, Task
from replearn.controllers.norm_optimal import NormOptimal
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.model.loading import load_robot
from replearn.motion.trajectory import Trajectory, default_motion, thesis_trajectory
from replearn.plants.rigid import RigidPlant
from replearn.runs.simulate import TrialSettings, run_trial

DT, DURATION, TRIALS = 1e-3, 2.0, 3
CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}
clock = time.process_time

#: the update's parts: (part, object, attribute) of each function wrapped; those missing in
#: this version of the code are skipped (the parts are named by what they do).
PARTS: tuple[tuple[str, Any, str], ...] = (
    ("fit", norm_optimal, "fit_parameters"),
    ("linearise", trial_model, "linearise"),
    ("linearise", norm_optimal, "linearise"),
    ("linearise", trial_model, "step_jacobians"),
    ("linearise", norm_optimal, "step_jacobians"),
    ("riccati", solvers.Riccati, "__init__"),
    ("riccati", solvers.Riccati, "solve"),
    ("simulate", norm_optimal, "simulate_reference"),
    ("simulate", trial_model, "simulate_reference"),
    ("simulate", norm_optimal, "simulate_linearised"),
)
NAMES = ("fit", "linearise", "riccati", "simulate", "rest")


class Parts:
    """Exclusive time per part of the calls made while installed (nested parts subtracted)."""

    def __init__(self) -> None:
        self.time: dict[str, float] = defaultdict(float)
        self._stack: list[list[float]] = []
        self._saved: list[tuple[Any, str, Any]] = []

    def install(self) -> None:
        """Wrap every function of :data:`PARTS` that exists."""
        for part, owner, attr in PARTS:
            fn = owner.__dict__.get(attr) if isinstance(owner, type) else getattr(owner, attr, None)
            if fn is None or getattr(fn, "_bench_part", None):
                continue
            self._saved.append((owner, attr, fn))
            setattr(owner, attr, self._wrap(part, fn))

    def remove(self) -> None:
        """Put the functions back."""
        for owner, attr, fn in reversed(self._saved):
            setattr(owner, attr, fn)
        self._saved.clear()

    def _wrap(self, part: str, fn: Callable) -> Callable:
        def timed(*args: Any, **kwargs: Any) -> Any:
            frame = [clock(), 0.0]  # start, time in nested parts
            self._stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                self._stack.pop()
                spent = clock() - frame[0]
                self.time[part] += spent - frame[1]
                if self._stack:
                    self._stack[-1][1] += spent

        timed._bench_part = True  # type: ignore[attr-defined]
        return timed


def setup(name: str) -> tuple[RigidPlant, Task, Trajectory]:
    """The true plant, the law's task (nominal model, 20 % error) and the motion."""
    robot = load_robot(name)
    traj = (
        thesis_trajectory("ch4", DURATION, DT)
        if name == "two_link_ch4"
        else default_motion(robot, DURATION, DT)
    )
    return RigidPlant(robot), Task(traj, robot.nominal(0.2)), traj


def run(law: Controller, plant: RigidPlant, task: Task, parts: Parts | None) -> dict[str, Any]:
    """Trials 1..TRIALS with the updates between them; times in s, the RMS errors."""
    settings = TrialSettings()
    law.reset(task)
    trials, updates, rms, split = [], [], [], []
    for k in range(1, TRIALS + 1):
        t0 = clock()
        trial = run_trial(plant, law, task.trajectory, k, settings)
        trials.append(clock() - t0)
        rms.append(float(np.sqrt(np.mean(trial.measured_error[1:] ** 2))))
        if k == TRIALS:
            break
        if parts is not None:
            parts.time.clear()
        t0 = clock()
        law.learn(trial)
        updates.append(clock() - t0)
        if parts is not None:
            split.append(dict(parts.time))
    return {"trial": trials, "update": updates, "rms": rms, "parts": split}


def main() -> None:
    """Print the figures per robot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--robots", nargs="+", default=["two_link_ch4", "panda"])
    parser.add_argument("--clock", choices=tuple(CLOCKS), default="cpu")
    args = parser.parse_args()
    global clock
    clock = CLOCKS[args.clock]
    print(
        f"{TRIALS} trials of {DURATION:g} s at dt {DT * 1e3:g} ms, RK4, model error 0.2; "
        f"median of {args.repeat} repeats, ms of {args.clock} time; "
        f"load average {os.getloadavg()[0]:.2f}"
    )
    parts = Parts()
    for name in args.robots:
        plant, task, _ = setup(name)
        runs: dict[str, list[dict[str, Any]]] = {"norm-optimal": [], "pd-feedforward": []}
        for _ in range(args.repeat):
            parts.install()
            try:
                runs["norm-optimal"].append(run(NormOptimal(), plant, task, parts))
            finally:
                parts.remove()
            runs["pd-feedforward"].append(run(PDFeedforward(), plant, task, None))
        no, pd = runs["norm-optimal"], runs["pd-feedforward"]

        def med(rows: list[dict[str, Any]], key: str, j: int) -> float:
            return float(np.median([r[key][j] for r in rows]))

        print(f"\n{name}: RMS e over the trials (norm-optimal) "
              + ", ".join(f"{x:.6e}" for x in no[0]["rms"]))  # fmt: skip
        t_trial = float(np.median([t for r in no for t in r["trial"]]))
        t_pd_trial = float(np.median([t for r in pd for t in r["trial"]]))
        t_pd_update = float(np.median([t for r in pd for t in r["update"]]))
        print(f"  trial: norm-optimal {1e3 * t_trial:.1f}, pd-feedforward {1e3 * t_pd_trial:.1f}"
              f"; pd-feedforward's update {1e3 * t_pd_update:.2f}")  # fmt: skip
        header = "".join(f"{p:>11}" for p in NAMES)
        print(f"  {'update':<9}{'total':>9}{header}{'update/trial':>14}{'NO/PD per trial':>17}")
        for j in range(TRIALS - 1):
            total = med(no, "update", j)
            cols = []
            for p in NAMES[:-1]:
                cols.append(float(np.median([r["parts"][j].get(p, 0.0) for r in no])))
            cols.append(total - sum(cols))
            per_no = t_trial + total
            per_pd = t_pd_trial + t_pd_update
            print(
                f"  {j + 1:<9}{1e3 * total:>9.1f}"
                + "".join(f"{1e3 * c:>11.1f}" for c in cols)
                + f"{total / t_trial:>14.2f}{per_no / per_pd:>17.2f}"
            )


if __name__ == "__main__":
    main()
