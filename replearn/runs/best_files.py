"""The files of a run's memory: the best trial's (or the last's) memory and feedforward.

``--save-memory`` and ``--export-feedforward`` are written while the run runs, each time a
trial becomes the best (:class:`BestFiles`, at most every
:data:`~replearn.runs.outputs.WRITE_EVERY_S`), and at its end or interrupt
(:func:`write_outputs`): at any moment the files on disk are a memory a robot can play.
Each write checks both before it writes either: a table with NaN or beyond the robot's
effort limits writes nothing.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from replearn.controllers.memory import (
    feedforward_table,
    refuse_non_finite,
    refuse_over_effort,
    write_table,
)
from replearn.controllers.memory import save_memory as save_memory_file
from replearn.errors import ReplearnError
from replearn.runs.config import RunConfig
from replearn.runs.history import History, RunStatus
from replearn.runs.outputs import Every, reason
from replearn.runs.supervisor import Supervisor

if TYPE_CHECKING:
    from replearn.controllers.base import Controller
    from replearn.runs.built import Built

__all__ = ["BestFiles", "write_files", "write_outputs"]


def write_outputs(
    history: History,
    built: Built,
    config: RunConfig,
    supervisor: Supervisor,
    last: bool,
    save_memory: str | Path | None,
    export_feedforward: str | Path | None,
    kept: BestFiles | None = None,
) -> list[str]:
    """The memory and feedforward of the best trial (or after the last), checked, written.

    Returns the outputs that could not be written, each with why. ``kept``: what the run
    wrote while it ran (a refusal says which trial's files are left on disk).

    Raises:
        ReplearnError: a refusal of the writer (a table with NaN, or beyond the effort
            limits), with ``history`` attached.
    """
    done = None if last else supervisor.restore_best()  # the memory the best trial ran on
    if done is None:  # the last (asked for, or a law that keeps no memory to go back to)
        done = history.trials[-1].index if len(history) else 0
        learner = supervisor.controller  # the law as the loop ran it (in its adapter)
        ready = supervisor.learning and supervisor.learns_last
        if history.status is RunStatus.COMPLETE and ready and learner is not None:
            learner.learn(history.trials[-1].as_told(built.known_delay))  # the next trial's
    history.memory_for = done + 1
    fix = (
        "export the best trial's (drop --save-last) or lower the gain"
        if last
        else "lower the gain or slow the motion (--duration)"
    )
    if kept is not None and kept.written is not None:
        fix += f"; the files on disk keep trial {kept.written}'s (the best while it ran)"
    try:
        return write_files(built.law, built, config, done, save_memory, export_feedforward, fix)
    except ReplearnError as exc:
        exc.history = history  # type: ignore[attr-defined]
        raise


def write_files(
    law: Controller,
    built: Built,
    config: RunConfig,
    done: int,
    save_memory: str | Path | None,
    export_feedforward: str | Path | None,
    fix: str,
) -> list[str]:
    """The memory ``law`` holds after ``done`` trials and its feedforward: checked, then written.

    Both are checked before either is written (a table with NaN or beyond the robot's effort
    limits writes nothing; ``fix`` says how to get a playable one). Returns the outputs that
    could not be written, each with why.
    """
    robot, reference = built.true_robot, built.told
    table = None
    if export_feedforward is not None:
        where = f"--export-feedforward {export_feedforward}"
        table = feedforward_table(law, reference, done + 1, built.plant)
        refuse_non_finite(table, where)
        refuse_over_effort(table, reference.trajectory.t, robot, where, fix)
    failed: list[str] = []
    if save_memory is not None:
        try:
            save_memory_file(save_memory, law, robot, reference.trajectory, config.to_json(), done)
        except OSError as exc:
            failed.append(f"the memory to {save_memory} ({reason(exc)})")
    if export_feedforward is not None and table is not None:
        try:
            write_table(export_feedforward, reference.trajectory.t, table, robot.joint_names)
        except OSError as exc:
            failed.append(f"the feedforward table to {export_feedforward} ({reason(exc)})")
    return failed


class BestFiles:
    """While a run runs: the best trial's memory and feedforward, written when it changes.

    After a trial that became the best (at most every :data:`WRITE_EVERY_S` of wall time,
    :class:`~replearn.runs.outputs.Every`, so a later best waits for the next trial after the
    wait), from a copy of the law with the memory that trial ran on: the law the loop runs
    is not touched. A refusal or a write that fails (whatever the error) leaves the files as
    they were and the run going on; the run's last write says it. ``written``: the trial
    whose files are on disk, None before one.
    """

    def __init__(
        self,
        built: Built,
        config: RunConfig,
        supervisor: Supervisor,
        save_memory: str | Path | None,
        export_feedforward: str | Path | None,
    ) -> None:
        self.built, self.config, self.supervisor = built, config, supervisor
        self.save_memory, self.export_feedforward = save_memory, export_feedforward
        self.every = Every()
        self.written: int | None = None
        self._tried: int | None = None

    def trial(self) -> None:
        """After a trial: write the best trial's files if it changed and a write is due."""
        if self.save_memory is None and self.export_feedforward is None:
            return
        best = self.supervisor.best_memory()
        if best is None or best[0] == self._tried or not self.every.ready():
            return
        started = time.monotonic()
        trial, memory = best
        self._tried = trial
        try:
            learner, law = copy.deepcopy((self.supervisor.controller, self.built.law))
            assert learner is not None
            learner.load_memory({k: np.array(v, copy=True) for k, v in memory.items()})
            failed = write_files(
                law, self.built, self.config, trial - 1, self.save_memory,
                self.export_feedforward, "",
            )  # fmt: skip
        except Exception:  # noqa: BLE001 - the run goes on; its last write says what failed
            failed = ["refused"]
        if not failed:
            self.written = trial
        self.every.done(started)
