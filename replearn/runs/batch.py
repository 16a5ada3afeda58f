"""Runs of the same robot that differ only in numbers, simulated in lockstep as one batch.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.runs.batch).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.runs.config import RunConfig
from replearn.runs.history import History, Resolved, RunStatus, keep_of
from replearn.runs.lockstep import Lane, lockstep_trial
from replearn.runs.simulate import DivergenceError, TrialSettings
from replearn.runs.supervisor import Supervisor

#: Python prefix of a motion given as a Trajectory object (api.PYTHON_MOTION).
_PYTHON_MOTION = "python:"
#: the fields that must be equal within a batch: one motion, one clock, one sensor chain.
KEY_FIELDS = (
    "robot",
    "lock",
    "lock_gripper",
    "plant",
    "trajectory",
    "motion",
    "duration",
    "dt",
    "trials",
    "integrator",
    "compiled",
    "saturate",
    "initial_error",
    "max_samples",
    "measure_delay",
    "command_delay",
    "encoder_resolution",
)


def refusal(config: RunConfig) -> str | None:
    """Why ``config`` cannot run in a batch (one line), or None if it can.

    Every law batches (:meth:`replearn.controllers.base.Controller.batched`) and so does
    every plant (a rigid one as one array, any other per run).
    """
    if config.payload_variation:
        return "payload_variation changes each run's true model per trial; not batched"
    if config.trajectory.startswith(_PYTHON_MOTION):
        return "a motion given from Python cannot be rebuilt from the config"
    return None


def batch_key(config: RunConfig) -> Hashable | None:
    """The group a config batches in (equal keys batch together), or None if it cannot."""
    if refusal(config) is not None:
        return None
    return tuple(getattr(config, f) for f in KEY_FIELDS)


def can_batch(configs: Sequence[RunConfig]) -> bool:
    """True when every config batches and all of them share one group."""
    keys = [batch_key(c) for c in configs]
    return bool(keys) and keys[0] is not None and all(k == keys[0] for k in keys)


def why_not(configs: Sequence[RunConfig]) -> str | None:
    """Why these configs cannot make one batch (one line), or None if they can."""
    if not configs:
        return "no runs"
    for i, c in enumerate(configs):
        reason = refusal(c)
        if reason is not None:
            return f"run {i}: {reason}"
    first = configs[0]
    for i, c in enumerate(configs[1:], 1):
        differ = [f for f in KEY_FIELDS if getattr(c, f) != getattr(first, f)]
        if differ:
            return f"run {i} differs from run 0 in {', '.join(differ)}"
    return None


def group_runs(configs: Sequence[RunConfig]) -> tuple[list[list[int]], list[int]]:
    """(groups of indexes that batch together, indexes that must run alone).

    A group lists its runs by law (stable): cut into batches, a batch then holds as few
    classes of law as it can (each class's command is one call per sample).
    """
    groups: dict[Hashable, list[int]] = {}
    alone = []
    for i, c in enumerate(configs):
        key = batch_key(c)
        if key is None:
            alone.append(i)
        else:
            groups.setdefault(key, []).append(i)
    ordered = [sorted(g, key=lambda i: configs[i].controller) for g in groups.values()]
    return ordered, alone


@dataclass
class Outcome:
    """One run of a batch: its History (None if it could not be built) and its error."""

    history: History | None
    error: BaseException | None = None


def run_batch(configs: Sequence[RunConfig], *, dynamics: str = "parallel") -> list[History]:
    """Run configs that batch (:func:`can_batch`) in lockstep; one History per config.

    A run that diverges does not stop the others: its History ends with status DIVERGED (as
    the History that ``replearn.run`` attaches to its DivergenceError).

    Args:
        configs: the runs, same group (:func:`batch_key`).
        dynamics: 'parallel' (pin.abaInParallel on one thread, the fastest) or 'loop'
            (pin.aba per run: bit for bit the single runs' arithmetic).

    Raises:
        ReplearnError: the configs do not batch (with the reason), or a run's own error
            (a bad gain, ...) as replearn.run would raise it.
    """
    outcomes = simulate_batch(configs, dynamics=dynamics)
    for o in outcomes:
        if o.error is not None and not isinstance(o.error, DivergenceError):
            raise o.error
    return [o.history for o in outcomes]  # type: ignore[misc]


class _Run:
    """One run's objects: what api.build made, its law reset, its History, its generator."""

    def __init__(self, config: RunConfig, robot: Robot | None = None) -> None:
        from replearn.controllers.adapters import adapt
        from replearn.controllers.memory import load_into
        from replearn.runs.api import build

        self.config = config
        built = build(config, robot=robot)
        self.built = built
        plant = built.plant
        law: Controller = adapt(built.law, plant)
        self.law = law
        reference = built.reference
        reference.trajectory.check_fits(plant.robot)
        self.lane = Lane(plant, law, reference, np.random.default_rng(config.seed), config.noise)
        law.reset(Task(built.told, built.nominal, plant.spec))  # as learn(): known_delay
        if config.memory is not None:  # as execute's prepare
            load_into(config.memory, law, built.true_robot, built.told.trajectory)
        self.history = History(
            Resolved.of(plant, law.name, reference, built.nominal),
            keep=keep_of(config.keep),
            true_robot=plant.robot,
        )
        self.done = False
        # as execute's: acting where the config supervises, else only watching
        self.supervisor = Supervisor(act=config.supervise, noise=config.noise)
        self.supervisor.start(law, reference.trajectory.steps, self.history.annotations)

    @property
    def error(self) -> BaseException | None:
        """The error of the run's last trial (a divergence), or None."""
        return self.lane.error

    def finish(self) -> Outcome:
        from replearn.runs.api import describe

        describe(self.history, self.config, self.built)
        return Outcome(self.history, self.lane.error)


def simulate_batch(configs: Sequence[RunConfig], *, dynamics: str = "parallel") -> list[Outcome]:
    """:func:`run_batch`'s work: an Outcome per config (its error kept, not raised).

    A run that cannot be built (a bad gain) or is not batchable once built gets its error
    as its outcome; the others run on.
    """
    if dynamics not in ("parallel", "loop"):
        raise ReplearnError(f"batch: dynamics is 'parallel' or 'loop'; got {dynamics!r}.")
    reason = why_not(configs)
    if reason is not None:
        raise ReplearnError(f"these runs do not batch: {reason}.")
    runs: list[_Run | None] = []
    outcomes: list[Outcome | None] = []
    # One robot for the batch: the runs share robot, lock and lock_gripper (batch_key), and
    # build() makes each run's payload and nominal model as new Robots from it.
    first = configs[0]
    try:
        robot = load_robot(first.robot, lock=first.lock, lock_gripper=first.lock_gripper)
    except ReplearnError as exc:
        return [Outcome(None, exc) for _ in configs]
    for config in configs:
        try:
            runs.append(_Run(config, robot))
            outcomes.append(None)
        except ReplearnError as exc:
            runs.append(None)
            outcomes.append(Outcome(None, exc))
    live = [r for r in runs if r is not None]
    if live:
        _learn_batch(live, configs[0], dynamics)
    return [o if o is not None else r.finish() for o, r in zip(outcomes, runs, strict=True)]  # type: ignore[union-attr]


def _learn_batch(runs: list[_Run], config: RunConfig, dynamics: str) -> None:
    """learn() for every run at once: a lockstep trial, then each law's own update."""
    settings = TrialSettings(
        integrator=config.integrator,
        saturate=config.saturate,
        noise=None,  # per run: Lane.noise
        initial_error=config.initial_error,
        measure_delay=config.measure_delay,
        command_delay=config.command_delay,
        resolution=config.encoder_resolution,
        compiled=config.compiled,  # 'off': the exact dynamics steps in Python too
    )
    trials = config.trials
    for k in range(1, trials + 1):
        active = [r for r in runs if not r.done]
        if not active:
            break
        results = lockstep_trial([r.lane for r in active], k, settings, dynamics)
        for run, trial in zip(active, results, strict=True):
            if trial is None and run.supervisor.diverged(run.error, k):  # type: ignore[arg-type]
                run.lane.error = None  # learning stopped; the trials go on with the best memory
                if k == trials:
                    run.history.end(RunStatus.COMPLETE)
                    run.done = True
                continue
            if trial is None:  # diverged: the error is the run's
                error = run.error
                assert isinstance(error, DivergenceError)
                run.history.end(RunStatus.DIVERGED, str(error))
                error.history = run.history
                run.done = True
                continue
            history = run.history
            summary = history.add(trial)
            learns = run.supervisor.review(trial, summary.metrics())
            stop = run.config.stop_rms
            if stop is not None and summary.rms_error < stop:
                history.end(RunStatus.STOPPED, "RMS error below stop_rms")
                run.done = True
                continue
            if k == trials:
                history.end(RunStatus.COMPLETE)
                run.done = True
            elif learns:
                run.law.learn(trial.as_told(run.config.known_delay))
                run.supervisor.learnt(trial)
