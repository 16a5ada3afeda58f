"""The default law's trial, Python against compiled: two-mode's trials 2.. (issue 24).

Per 2 s trial at dt = 1 ms, RK4, two-mode with its default gains and options on the default
run's setup (``replearn.runs.api.build``: the model 20 % off), after one learnt trial (so its
S_hat_1 is a table and the compiled trial covers it): best thread-CPU time over ``--repeat``
interleaved rounds of run_trial with compiled='off' (the Python loop, what every two-mode trial
ran before) and 'auto', and max |dq| between them. Then ``replearn.run(trials=T)`` per trial
(process CPU, updates and the first, Python, trial included), 'off' against 'auto'.

    PYTHONPATH=. python benchmarks/bench_two_mode.py [--repeat 7] [--trials 10]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import replearn
from replearn.controllers.adapters import adapt
from replearn.core.task import Task
from replearn.runs.api import build
from replearn.runs.config import RunConfig
from replearn.runs.simulate import TrialSettings, run_trial

sys.path.insert(0, str(Path(__file__).parent))
from bench_trial import best_of  # noqa: E402

ROBOTS = ("two_link_ch4", "panda")


def prepared(robot: str):
    """Plant, two-mode after one learnt trial, and the trajectory of a 2 s default run."""
    b = build(RunConfig(robot=robot, controller="two-mode", duration=2.0))
    law = adapt(b.law, b.plant)
    law.reset(Task(b.reference, b.nominal, b.plant.spec))
    traj = b.reference.trajectory
    law.learn(run_trial(b.plant, law, traj, 1, TrialSettings(compiled="off")))
    return b.plant, law, traj


def per_trial(robot: str, compiled: str, trials: int) -> float:
    """Process CPU seconds per trial of ``replearn.run`` (updates included)."""
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        replearn.run(robot, trials=trials, duration=2.0, compiled=compiled)
    return (time.process_time() - t0) / trials


def main() -> None:
    """Print the figures per robot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    print("two-mode trial 2, 2 s at 1 ms, RK4: best thread CPU, ms")
    print(f"{'robot':<14}{'python':>9}{'compiled':>10}{'ratio':>8}  {'max |dq|':>9}")
    for robot in ROBOTS:
        plant, law, traj = prepared(robot)
        off, auto = (TrialSettings(compiled=c) for c in ("off", "auto"))
        a = run_trial(plant, law, traj, 2, off)
        b = run_trial(plant, law, traj, 2, auto)
        dq = float(np.abs(a.q - b.q).max())
        t_off, t_auto = best_of(
            args.repeat,
            lambda: run_trial(plant, law, traj, 2, off),  # noqa: B023
            lambda: run_trial(plant, law, traj, 2, auto),  # noqa: B023
            clock=time.thread_time,
        )
        print(f"{robot:<14}{t_off * 1e3:9.1f}{t_auto * 1e3:10.1f}{t_off / t_auto:8.2f}  {dq:9.1e}")
    print(f"replearn.run(trials={args.trials}, duration=2) two-mode: process CPU per trial, ms")
    for robot in ROBOTS:
        off = per_trial(robot, "off", args.trials)
        auto = per_trial(robot, "auto", args.trials)
        print(f"{robot:<14}{off * 1e3:9.1f}{auto * 1e3:10.1f}{off / auto:8.2f}")


if __name__ == "__main__":
    main()
