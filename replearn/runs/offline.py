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

Supervised (the config's ``supervise``, ``--supervise``; on by default) the rounds are
watched as the trials of a simulated run are (:mod:`replearn.runs.supervisor`, the same
rules): the memory file a round writes also holds the supervisor's
:class:`~replearn.runs.record.Record` (``supervision/...`` members), which the next round
takes up (:func:`round_supervisor`): the law's back-offs are re-applied to the law just
reset, the logged trial is reviewed, and after a rise the memory written is the best round's
(at the lower gain) and the table what that memory plays (:func:`learn_round`). A memory
without a record (an older file, one of ``replearn run``) starts a fresh one. Off, the law
learns as given; the record is still kept (watched, not acted on).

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
from replearn.runs.record import Record
from replearn.runs.simulate import clipped_steps
from replearn.runs.supervisor import Supervisor

#: the members of a memory file that hold the supervisor's record (``supervision/NAME``).
RECORD_PREFIX = "supervision/"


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


def round_supervisor(config: Any, law: Any, steps: int, act: bool) -> Supervisor:
    """The supervisor of this round, bound to the law that :func:`prepared_law` made.

    The record in the config's memory (``--memory``) is taken up, or a fresh one where the
    file has none; with ``act`` the law's back-offs so far are re-applied to it
    (``Controller.back_off`` with each recorded factor), so that it learns at the recorded
    gain. ``act`` False: the supervisor only watches and the law keeps its gain.

    Raises:
        ReplearnError: the record is not readable, or the law refuses a recorded back-off.
    """
    from replearn.controllers.memory import read_part

    record = Record()
    if config.memory is not None:
        part = read_part(config.memory, RECORD_PREFIX)
        if part:
            record = Record.from_arrays(part, f"--memory {config.memory}")
        elif act:
            warnings.warn(
                f"--memory {config.memory} has no supervision record (written by replearn "
                "run or an older replearn learn): the supervisor starts afresh from this round.",
                ReplearnWarning,
                stacklevel=2,
            )
    supervisor = Supervisor(act=act, noise=bool(config.noise or config.payload_variation > 0))
    supervisor.resume(record)
    if act:
        for factor in record.factors:
            if not law.back_off(factor):
                raise ReplearnError(
                    f"--memory {config.memory}: its record has {law.name} backed off to "
                    f"{record.gain_scale:.3g} of its gain, but the law cannot lower its gain; "
                    "give the config the memory was learnt with, or --supervise off."
                )
    supervisor.start(law, steps)
    return supervisor


def learn_round(law: Any, trial: Any, supervisor: Supervisor) -> bool:
    """Review the logged trial and, unless it rose, learn from it; whether the law learnt.

    As the trial loop (:func:`replearn.runs.loop.learn`): a rise puts back the best round's
    memory with the gain lowered (one line), an update that fails or leaves NaN or inf is
    undone the same way. A supervisor that only watches lets the law learn as given.

    Raises:
        ReplearnError: unsupervised, the law's update failed (a singular matrix).
    """
    learns = supervisor.review(trial)
    if not supervisor.act:
        learns = True  # the law as given
    if not learns:
        return False
    try:
        law.learn(trial)
    except (np.linalg.LinAlgError, ArithmeticError) as exc:
        if not supervisor.update_failed(exc, trial.index):
            raise ReplearnError(
                f"{law.name}'s update after trial {trial.index} failed ({type(exc).__name__}: "
                f"{exc}); nothing is written (--supervise on goes back to the best memory)."
            ) from None
        return False
    acted = len(supervisor.events)
    supervisor.learnt(trial)
    return len(supervisor.events) == acted  # else its update was undone


def write_next(
    law: Any,
    robot: Any,
    reference: Any,
    config: Any,
    index: int,
    out: str | None,
    save: str | None,
    record: Record | None = None,
) -> None:
    """The feedforward of trial ``index`` to ``out``, the memory to ``save``.

    Both are computed and checked before either is written: a NaN or inf in the memory or the
    table, or a table beyond the robot's effort limits, writes nothing, and the files keep
    their last good version. ``record``: the supervisor's, written into the memory file beside
    the memory.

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
    from replearn.runs.api import build
    from replearn.runs.outputs import reason

    tr = reference.trajectory
    if law.keeps_memory:
        refuse_non_finite(law.memory_state(), f"the memory of {law.name} after this trial")
    extra = None
    if record is not None:
        refuse_non_finite(record.best_memory or {}, "the supervisor's best memory")
        extra = {RECORD_PREFIX + k: v for k, v in record.to_arrays().items()}
    table = None
    if out is not None:
        # flexible joints: the law reads the motors too, on the desired motion
        plant = build(config).plant if config.plant.kind == "flexible" else None
        table = feedforward_table(law, reference, index, plant)
        refuse_non_finite(table, f"--out {out}")
        refuse_over_effort(table, tr.t, robot, f"--out {out}", "lower the gain in --config")
    flag, path = "--save-memory", save
    try:
        if save is not None:
            meta_config = json.loads(config.to_json())
            meta_config["memory"] = None
            config_json = json.dumps(meta_config, indent=2)
            save_memory(save, law, robot, tr, config_json, index - 1, extra)
        flag, path = "--out", out
        if out is not None and table is not None:
            write_table(out, tr.t, table, robot.joint_names)
    except OSError as exc:
        raise ReplearnError(
            f"{flag} {path}: could not write it ({reason(exc)}); give a writable path (the "
            "inputs are unchanged, so the same command can be run again)."
        ) from None
