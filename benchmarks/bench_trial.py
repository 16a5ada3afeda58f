"""Cost of one replearn trial against a bare Python loop of the same Pinocchio calls.

One 2 s trial at dt = 1 ms with RK4, under PD plus a learned feedforward (`pd-feedforward`,
after one learning step so that its feedforward is non-zero), on the thesis two-link arm and on
the Panda. The bare loop does the same work with nothing around it: four ``pin.aba`` calls per
step, the PD + feedforward arithmetic once per step, saturation at the effort limits, the
states and commands written into preallocated arrays. Both are timed in the same run,
interleaved, best CPU time of ``--repeat``; the figure of merit is replearn / bare (target <= 1.2).

    /tmp/venv/bin/python benchmarks/bench_trial.py [--repeat 7] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time
from functools import partial

import numpy as np
import pinocchio as pin

from replearn.controllers.base import Task
from replearn.controllers.pd_feedforward import PDFeedforward
from replearn.model.loading import load_robot
from replearn.motion.trajectory import default_motion, thesis_trajectory
from replearn.plants.rigid import RigidPlant
from replearn.runs.simulate import TrialSettings, run_trial

DT, DURATION, TARGET = 1e-3, 2.0, 1.2


def prepare(name: str):
    """Plant, trained controller (one learning step), trajectory and settings for a robot."""
    robot = load_robot(name)
    traj = (
        thesis_trajectory("ch4", DURATION, DT)
        if name == "two_link_ch4"
        else default_motion(robot, DURATION, DT)
    )
    plant = RigidPlant(robot)
    law = PDFeedforward()
    law.reset(Task(traj, robot.nominal(0.2)))
    settings = TrialSettings(compiled="off")  # the Python loop (bench_compiled_trial.py: the other)
    first = run_trial(plant, law, traj, 1, settings)
    law.learn(first)
    assert np.abs(law.H).max() > 0, "the feedforward should be non-zero after one trial"
    return plant, law, traj, settings


def replearn_trial(plant, law, traj, settings) -> np.ndarray:
    """The trial as replearn runs it (trial 2, after one learning step)."""
    return run_trial(plant, law, traj, 2, settings).q


def bare_trial(plant, law, traj) -> np.ndarray:
    """The same trial written out by hand: RK4 on pin.aba, PD + feedforward, saturation."""
    model, data = plant.robot.model, plant.robot.data
    n, N, dt = plant.dof, traj.steps, traj.dt
    kp, kd, H, qd, vd = law.kp, law.kd, law.H, traj.q, traj.v
    effort = plant.robot.limits.effort
    q_all, v_all = np.empty((N + 1, n)), np.empty((N + 1, n))
    u_all, fb_all = np.empty((N, n)), np.empty((N, n))
    q, v = traj.q[0].copy(), traj.v[0].copy()
    h = 0.5 * dt
    for i in range(N):
        q_all[i], v_all[i] = q, v
        fb = -kp * (q - qd[i]) - kd * (v - vd[i])
        u = np.minimum(np.maximum(fb + H[i], -effort), effort)
        fb_all[i], u_all[i] = fb, u
        a1 = pin.aba(model, data, q, v, u)
        q2, v2 = q + h * v, v + h * a1
        a2 = pin.aba(model, data, q2, v2, u)
        q3, v3 = q + h * v2, v + h * a2
        a3 = pin.aba(model, data, q3, v3, u)
        q4, v4 = q + dt * v3, v + dt * a3
        a4 = pin.aba(model, data, q4, v4, u)
        q = q + (dt / 6.0) * (v + 2.0 * (v2 + v3) + v4)
        v = v + (dt / 6.0) * (a1 + 2.0 * (a2 + a3) + a4)
    q_all[N], v_all[N] = q, v
    return q_all


def best_of(repeat: int, *calls, clock=time.process_time):
    """Best CPU time of each call, the calls interleaved so that load hits both alike.

    CPU time of this process (``clock``; not wall time): on a machine shared with other jobs
    it counts what the trial costs rather than how long the scheduler kept it waiting.
    """
    best = [np.inf] * len(calls)
    for _ in range(repeat):
        for k, call in enumerate(calls):
            t0 = clock()
            call()
            best[k] = min(best[k], clock() - t0)
    return best


def main() -> None:
    """Print the figures per robot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--profile", action="store_true", help="cProfile one replearn trial")
    args = parser.parse_args()
    print(f"one {DURATION:g} s trial at dt {DT * 1e3:g} ms, RK4, pd-feedforward after 1 step")
    print(f"{'robot':<14}{'replearn ms':>12}{'bare ms':>10}{'ratio':>8}  {'max |dq|':>9}")
    for name in ("two_link_ch4", "panda"):
        plant, law, traj, settings = prepare(name)
        # Same arithmetic, so the same motion (up to rounding): a check that they compare alike.
        dq = np.abs(replearn_trial(plant, law, traj, settings) - bare_trial(plant, law, traj))
        t_rep, t_bare = best_of(
            args.repeat,
            partial(replearn_trial, plant, law, traj, settings),
            partial(bare_trial, plant, law, traj),
        )
        ratio = t_rep / t_bare
        flag = "ok" if ratio <= TARGET else f"above {TARGET}"
        print(
            f"{name:<14}{1e3 * t_rep:>12.1f}{1e3 * t_bare:>10.1f}{ratio:>8.2f}  "
            f"{dq.max():>9.1e}  {flag}"
        )
        if args.profile:
            prof = cProfile.Profile()
            prof.runcall(replearn_trial, plant, law, traj, settings)
            pstats.Stats(prof).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
