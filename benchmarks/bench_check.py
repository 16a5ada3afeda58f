"""The convergence check's cost and peak memory beside one simulated trial, on the Panda.

Run: PYTHONPATH=. python benchmarks/bench_check.py [robot] [--exact]

Both are timed under tracemalloc, which slows numpy-heavy Python loops alike, one after the
other in the same process (so the machine's load is the same for both). The check is the
fast one (frozen-time frequency response and the lifted diagonal blocks); ``--exact`` adds
the lifted power iteration (``check(..., exact=True)``) beside it.
"""

import sys
import time
import tracemalloc

from replearn import load_robot
from replearn.controllers import make_controller
from replearn.controllers.base import Task
from replearn.motion.trajectory import default_motion
from replearn.plants import RigidPlant
from replearn.runs.check import check
from replearn.runs.simulate import run_trial


def measure(fn):
    tracemalloc.start()
    t = time.perf_counter()
    out = fn()
    seconds = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return out, seconds, peak


def main(name="panda", *flags):
    exact = "--exact" in flags
    robot = load_robot(name)
    tr = default_motion(robot)
    model = robot.nominal(0.2)
    plant = RigidPlant(robot)
    print(f"{name}: {tr.steps} steps of {tr.dt * 1e3:g} ms, dof {robot.dof}")
    for law in ("pd-feedforward", "arimoto-pd", "gradient", "norm-optimal"):
        c = make_controller(law)
        c.reset(Task(tr, model))
        _, trial_s, trial_mb = measure(lambda c=c: run_trial(plant, c, tr))
        result, check_s, check_mb = measure(
            lambda law=law: check(plant, make_controller(law), tr, model)
        )
        print(
            f"  {law:15s} one trial {trial_s:6.2f} s, {trial_mb:6.1f} MB peak | check "
            f"{check_s:6.2f} s ({check_s / trial_s:5.1f} trials), {check_mb:6.1f} MB peak | "
            f"{result.report()}"
        )
        if exact:
            result, check_s, check_mb = measure(
                lambda law=law: check(plant, make_controller(law), tr, model, exact=True)
            )
            print(
                f"  {'':15s} exact check {check_s:6.2f} s ({check_s / trial_s:5.1f} trials), "
                f"{check_mb:6.1f} MB peak | {result.report()}"
            )


if __name__ == "__main__":
    main(*sys.argv[1:])
