"""``replearn learn``: one trial measured elsewhere (a robot, another simulator) learnt from.

The run's config (``--config``: the robot, its model, the motion, dt, the law and its gains)
says what was meant; the trial log (``--trial LOG.csv``, or a ROS 2 bag's JointState topic:
:mod:`replearn.runs.logs`) what happened: ``t``, then per joint
``q_NAME`` (rad), ``dq_NAME`` (rad/s) and ``u_NAME`` (the command that was applied, N m,
held over [t_i, t_{i+1}); the last row's is not used), and ``force_K`` (N) where a force is
measured. A log off the motion's grid (jitter, an absolute start, another rate, dropped
samples) is resampled onto it (:func:`replearn.runs.logs.on_grid`); other joints' columns
are ignored. The law is reset on the config, its memory loaded (``--memory``), and the trial
replayed through it: the law is asked for its command at every logged measurement (which
rebuilds what it computes within a trial: two-mode's S_hat_k, sadegh's w_hat, the parts
u_feedback and u_feedforward), then ``law.learn(trial)`` is called, the very update the
simulated loop calls between trials. ``--out`` writes the next trial's feedforward (CSV,
``t`` plus a column per joint) and ``--save-memory`` the updated memory.

Without ``--trial`` it writes the feedforward and memory of the first trial (round 0).

With ``known_delay = k`` (the config's field, or ``--known-delay K``) the logged q and dq are
the robot's readings, k samples late: the law is given the motion k samples late, as in a
simulated run (:func:`replearn.runs.loop.learn`), so that the next feedforward makes the true
motion follow the desired one; the trial's RMS error is then of the late readings against the
late motion (the true error k samples late, the first k samples at the start).
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.fileio import as_path
from replearn.runs.logs import DEFAULT_TOPIC, on_grid, read_log
from replearn.runs.simulate import clipped_steps


def prepared_law(config: Any) -> tuple[Any, Any, Any, int]:
    """The law reset on the config's task, its memory loaded; the robot, reference, trials.

    Returns:
        (law, robot, the reference the law is given (``known_delay`` samples late), the
        number of trials the loaded memory has learnt from).
    """
    from replearn.controllers.base import Task
    from replearn.controllers.memory import load_into
    from replearn.runs.api import build

    built = build(config)
    law, robot, reference = built.law, built.true_robot, built.told
    law.reset(Task(reference, built.nominal, built.plant.spec))
    done = 0
    if config.memory is not None:
        done = int(load_into(config.memory, law, robot, reference.trajectory).get("trials", 0))
    return law, robot, reference, done


def read_trial(
    path: str | Path,
    law: Any,
    robot: Any,
    reference: Any,
    index: int,
    topic: str = DEFAULT_TOPIC,
) -> Any:
    """A Trial from a log (CSV or ROS 2 bag), its command parts replayed through ``law``.

    The log is read by :func:`replearn.runs.logs.read_log` (a bag's JointState effort is the
    applied command); see the module for the rest.

    A log off the motion's grid (stamps with jitter, a start that is not 0, another rate,
    dropped samples) is resampled onto it by :func:`replearn.runs.logs.on_grid` (q cubic in
    the logged q and q', q' linear, u the command in force mid-step), with one line saying
    so; a log on the grid is used as it is.

    Raises:
        ReplearnError: no file, a missing column (named), a non-number, a gap of more than
            ``MAX_GAP`` dt between samples, or a log that does not reach the motion's end.
    """
    from replearn.core.trial import Trial
    from replearn.plants.base import Measurement

    p = as_path(path, "--trial")
    where = f"--trial {p}"
    log = read_log(p, robot.joint_names, need=("dq", "u"), topic=topic, flag="--trial")
    tr = reference.trajectory
    log, done = on_grid(log, tr.t, where)
    if done is not None:
        warnings.warn(
            f"{where}: {done.samples} samples from t = {done.start:.9g} s (made 0) are resampled "
            f"onto the motion's {tr.t.size} at dt {tr.dt:g} s (times up to {done.jitter:.3g} s "
            f"off the grid, largest gap {done.gap:.3g} s, the log ends at {done.end:.6g} s): q "
            "cubic in the logged q and q', q' linear, u the command in force mid-step.",
            ReplearnWarning,
            stacklevel=2,
        )
    assert log.dq is not None and log.u is not None  # read_log's need
    q, v, u_log, force = log.q, log.dq, log.u[:-1], log.force
    if reference.force is not None and force is None:
        raise ReplearnError(
            f"--trial {p}: this task presses on a surface; log the force as CSV columns "
            "force_0, ... (a JointState bag has none)."
        )
    N, n = tr.steps, robot.dof
    fb, ff = np.empty((N, n)), np.empty((N, n))
    law.start_trial(index)
    for i in range(N):
        y = Measurement(q[i].copy(), v[i].copy())
        if force is not None:
            y = y._replace(force=force[i].copy())
        fb[i], ff[i] = law.command(i, y)
    effort = robot.limits.effort
    saturated = clipped_steps(fb + ff, effort)
    trial = Trial(
        index=index,
        desired=tr,
        q=q,
        v=v,
        q_measured=q.copy(),
        v_measured=v.copy(),
        u=u_log,
        u_feedback=fb,
        u_feedforward=ff,
        saturated_steps=saturated,
        force=force,
        force_desired=reference.force,
        record=law.record(),
    )
    replayed = np.clip(fb + ff, -effort, effort)
    gap = float(np.max(np.abs(replayed - u_log)))
    trial.figures["replay_gap"] = gap
    if gap > 1e-6 * max(1.0, float(np.max(np.abs(u_log)))):
        print(
            f"replearn: warning: the logged command differs from what {law.name} would have "
            f"given by up to {gap:.3g} N m ("
            + ("in part the resampling's: its states are between samples; " if done else "")
            + "other gains or feedback on the robot?); the law learns from the logged states "
            "with its own feedback.",
            file=sys.stderr,
        )
    return trial


def write_next(
    law: Any,
    robot: Any,
    reference: Any,
    config: Any,
    index: int,
    out: str | None,
    save: str | None,
) -> None:
    """The feedforward of trial ``index`` to ``out``, the memory to ``save``.

    Both are computed and checked before either is written: a NaN or inf in the memory or the
    table, or a table beyond the robot's effort limits, writes nothing, and the files keep
    their last good version.

    Raises:
        ReplearnError: the memory or the table is not finite, or an output cannot be written
            (which, and why), in one line.
    """
    from replearn.controllers.memory import (
        feedforward_table,
        refuse_non_finite,
        refuse_over_effort,
        save_memory,
        write_table,
    )
    from replearn.runs.outputs import reason

    tr = reference.trajectory
    if type(law).memory_fields:
        refuse_non_finite(law.memory_state(), f"the memory of {law.name} after this trial")
    table = None
    if out is not None:
        table = feedforward_table(law, reference, index)
        refuse_non_finite(table, f"--out {out}")
        refuse_over_effort(table, tr.t, robot, f"--out {out}", "lower the gain in --config")
    flag, path = "--save-memory", save
    try:
        if save is not None:
            meta_config = json.loads(config.to_json())
            meta_config["memory"] = None
            save_memory(save, law, robot, tr, json.dumps(meta_config, indent=2), index - 1)
        flag, path = "--out", out
        if out is not None and table is not None:
            write_table(out, tr.t, table, robot.joint_names)
    except OSError as exc:
        raise ReplearnError(
            f"{flag} {path}: could not write it ({reason(exc)}); give a writable path (the "
            "inputs are unchanged, so the same command can be run again)."
        ) from None
