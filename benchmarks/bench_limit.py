"""Every row of issue 24's table from one interleaved run: replearn against the compiled limit.

Per 2 s trial at dt = 1 ms, RK4, pd-feedforward after one learning step (so its table is not
zero), on the thesis two-link arm and the Panda, minimum thread-CPU time over ``--repeat``
interleaved rounds (the machine is shared: CPU time counts the work, not the waiting):

- replearn's trial, the Python loop (``run_trial``, compiled='off'), and the compiled trial
  (compiled='on', :mod:`replearn.runs.compiled`);
- the same work as a plain Python loop over ``pin.aba`` (``bench_trial.bare_trial``);
- the limit: a plain C++ loop of the same work on Pinocchio's header-only aba at -O3
  (``reference_trial.cpp``, built here);
- MuJoCo's RK4 with the PD in a Python loop, and ``mujoco.rollout`` replaying the torques (a
  C loop), on the same URDF without its joint damping and friction;
- ``replearn.run(trials=T)`` per trial for two-mode, norm-optimal and pd-feedforward (the
  updates included; process CPU time, one run each);
- a batch of ``--runs`` Panda runs of pd-feedforward and of two-mode in lockstep
  (:func:`replearn.runs.batch.run_batch`), per run-trial, against one such run alone.

Every row is printed with its ratio to the C++ loop of the same robot; the targets of the
issue are ratios too: compiled / C++ <= 1.2 (Panda), norm-optimal / pd-feedforward per trial
<= 2, batched / single <= 0.3.

    PYTHONPATH=. python benchmarks/bench_limit.py [--repeat 7] [--trials 10] [--runs 16]
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

import replearn
from replearn.runs import compiled
from replearn.runs.api import config_of
from replearn.runs.batch import run_batch
from replearn.runs.simulate import TrialSettings, run_trial

sys.path.insert(0, str(Path(__file__).parent))
from bench_compiled_trial import build_reference, load_reference, reference_call  # noqa: E402
from bench_trial import bare_trial, best_of, prepare  # noqa: E402

ROBOTS = ("two_link_ch4", "panda")


def mujoco_calls(plant, law, traj) -> tuple[Callable[[], object], Callable[[], object]]:
    """(MuJoCo RK4 with the PD in Python, mujoco.rollout replaying that trial's torques)."""
    import mujoco
    from mujoco import rollout

    from replearn.plants.mujoco import mujoco_urdf

    xml = re.sub(r"<dynamics[^>]*/>", "", mujoco_urdf(plant.robot))
    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = traj.dt
    data = mujoco.MjData(model)
    kp, kd, H, qd, vd = law.kp, law.kd, law.H, traj.q, traj.v
    effort = plant.robot.limits.effort
    N = traj.steps
    U = np.empty((N, plant.dof))

    def python_loop() -> np.ndarray:
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:] = traj.q[0], traj.v[0]
        for i in range(N):
            fb = -kp * (data.qpos - qd[i]) - kd * (data.qvel - vd[i])
            U[i] = np.minimum(np.maximum(fb + H[i], -effort), effort)
            data.qfrc_applied[:] = U[i]
            mujoco.mj_step(model, data)
        return data.qpos.copy()

    python_loop()  # the torques the replay plays
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:] = traj.q[0], traj.v[0]
    start = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, start, spec)
    control = U[None].copy()

    def replay() -> np.ndarray:
        state, _ = rollout.rollout(
            model, data, start, control, control_spec=mujoco.mjtState.mjSTATE_QFRC_APPLIED
        )
        return state

    return python_loop, replay


def per_trial(robot: str, law: str, trials: int) -> float:
    """Process CPU seconds per trial of ``replearn.run`` (updates included)."""
    t0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        replearn.run(robot, controller=law, trials=trials, duration=2.0)
    return (time.process_time() - t0) / trials


def batch_ratio(law: str, runs: int, trials: int) -> tuple[float, float]:
    """(batched CPU s per run-trial, single-run CPU s per trial) on the Panda, 2 s trials."""
    configs = [config_of("panda", controller=law, trials=trials, duration=2.0, seed=k + 1)
               for k in range(runs)]  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.process_time()
        run_batch(configs)
        batched = (time.process_time() - t0) / (runs * trials)
        t0 = time.process_time()
        replearn.run(configs[0])
        single = (time.process_time() - t0) / trials
    return batched, single


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--trials", type=int, default=10, help="trials of each replearn.run")
    parser.add_argument("--runs", type=int, default=64, help="runs in the batch")
    parser.add_argument("--batch-trials", type=int, default=2)
    args = parser.parse_args()
    lib = compiled.library()
    if isinstance(lib, str):
        raise SystemExit(f"no compiled trial here: {lib}")
    rows: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        so = Path(tmp) / "reference_trial.so"
        built = build_reference(so)
        ref = load_reference(so)
        for name in ROBOTS:
            plant, law, traj, _ = prepare(name)
            python, native = TrialSettings(compiled="off"), TrialSettings(compiled="on")
            mj_loop, mj_replay = mujoco_calls(plant, law, traj)
            calls = {
                "replearn trial, Python loop (run_trial)": lambda: run_trial(  # noqa: B023
                    plant, law, traj, 2, python),  # noqa: B023
                "replearn trial, compiled (compiled=on)": lambda: run_trial(  # noqa: B023
                    plant, law, traj, 2, native),  # noqa: B023
                "plain Python loop over pin.aba": lambda: bare_trial(plant, law, traj),  # noqa: B023
                "C++ loop, header-only aba, -O3 (the limit)": reference_call(ref, plant, law, traj),
                "MuJoCo RK4, PD in a Python loop": mj_loop,
                "mujoco.rollout replaying the torques": mj_replay,
            }  # fmt: skip
            times = best_of(args.repeat, *calls.values(), clock=time.thread_time)
            for label, t in zip(calls, times, strict=True):
                rows.setdefault(label, {})[name] = t
            for law_name in ("two-mode", "norm-optimal", "pd-feedforward"):
                label = f"replearn.run(trials={args.trials}) {law_name}, per trial"
                rows.setdefault(label, {})[name] = per_trial(name, law_name, args.trials)
    for law_name in ("pd-feedforward", "two-mode"):
        batched, single = batch_ratio(law_name, args.runs, args.batch_trials)
        rows[f"batch of {args.runs} Panda runs, {law_name}, per run-trial"] = {"panda": batched}
        rows[f"one Panda run alone, {law_name}, per trial"] = {"panda": single}
    limit = rows["C++ loop, header-only aba, -O3 (the limit)"]
    print(f"C++ loop built in {built:.0f} s. Per 2 s trial at 1 ms, RK4; min thread-CPU of "
          f"{args.repeat} interleaved rounds (runs: process CPU).")  # fmt: skip
    print(f"{'implementation':<56}{'two-link ms':>12}{'x C++':>7}{'Panda ms':>10}{'x C++':>7}")
    for label, by_robot in rows.items():
        cells = ""
        for name in ROBOTS:
            t = by_robot.get(name)
            cells += "" if t is None else f"{1e3 * t:>12.1f}{t / limit[name]:>7.2f}"
            cells += " " * 19 if t is None else ""
        print(f"{label:<56}{cells}")
    run = f"replearn.run(trials={args.trials})"
    for name in ROBOTS:
        nopt = rows[f"{run} norm-optimal, per trial"][name]
        ratio = nopt / rows[f"{run} pd-feedforward, per trial"][name]
        print(f"{name}: norm-optimal / pd-feedforward per trial = {ratio:.2f} (target <= 2)")
    for law_name in ("pd-feedforward", "two-mode"):
        b = rows[f"batch of {args.runs} Panda runs, {law_name}, per run-trial"]["panda"]
        s = rows[f"one Panda run alone, {law_name}, per trial"]["panda"]
        print(f"panda: batched / single {law_name} = {b / s:.2f} (target <= 0.3)")
    c = rows["replearn trial, compiled (compiled=on)"]["panda"] / limit["panda"]
    print(f"panda: compiled trial / C++ loop = {c:.2f} (target <= 1.2)")


if __name__ == "__main__":
    main()
