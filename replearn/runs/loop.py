"""Trial after trial: the repetitive operational mode."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from replearn.controllers.adapters import adapt
from replearn.controllers.base import Controller
from replearn.core.task import PlantSpec, Task
from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Plant
from replearn.runs.history import History, Keep, Resolved, RunInterrupted, RunStatus, keep_of
from replearn.runs.simulate import DivergenceError, TrialSettings, run_trial
from replearn.runs.supervisor import Supervisor, supervisor_for

Progress = Callable[[int, int, dict[str, float]], None]
#: called with the History after each finished trial (the command line saves it there).
OnTrial = Callable[[History], None]


def learn(
    plant: Plant,
    controller: Controller,
    reference: Reference | Trajectory,
    model: Robot,
    *,
    knowledge: PlantSpec = None,
    known_delay: int = 0,
    trials: int = 10,
    stop_rms: float | None = None,
    settings: TrialSettings | None = None,
    seed: int = 0,
    payload_variation: float = 0.0,
    progress: Progress | None = None,
    on_trial: OnTrial | None = None,
    prepare: Callable[[Controller], None] | None = None,
    supervise: bool | Supervisor = True,
    keep: Keep | str = Keep.FIRST_BEST_LAST,
) -> History:
    """Repeat the task: reset the controller, then run trials and let it learn after each.

    Args:
        plant: the true system.
        controller: the law; it is reset here, so a controller can be reused. A law for
            rigid arms on a flexible, constrained or wall plant runs inside the adapter for
            that plant (:func:`replearn.controllers.adapters.adapt`, default adapter options).
        reference: the desired motion (and force), the same every trial.
        model: the nominal robot the controller is given.
        knowledge: what the controller is told of the plant (``Task.plant``); None for the
            plant's own spec (its datasheet: ``plant.spec``).
        known_delay: what the controller is told of its readings: they arrive this many
            samples late (whole samples >= 0). It is given the desired motion (and force) that
            late (:meth:`~replearn.motion.reference.Reference.delayed`) and learns from each
            trial as :meth:`~replearn.core.trial.Trial.as_told` shows it, so that its late
            reading follows the late motion and the true motion follows the desired one; the
            History's trials are the true ones (their errors are the true tracking errors).
        trials: how many trials at most (>= 1).
        stop_rms: stop early once a trial's RMS position error is below this (rad).
        settings: integrator, saturation, noise, initial-state error.
        seed: seeds the generator of noise and payload draws.
        payload_variation: from trial 2 on, the mass and inertia of the true plant's last
            body (with what it carries) change by this fraction times a draw in [-1, 1]
            (ch. 8's "10 % payload variation"); the controller is not told.
        progress: called after each trial with (trial, trials, its figures).
        on_trial: called with the History after each finished trial.
        prepare: called with the controller once it is reset, before the first trial (to
            load a saved memory in place of what reset made: ``--memory``).
        supervise: True: a :class:`~replearn.runs.supervisor.Supervisor` goes back to the best
            trial's memory and lowers the law's learning gain when a trial gets worse, and
            lets the trials go on without learning after a divergence; False: the law as
            printed (the thesis cases); or a Supervisor to use (and read after the run).
        keep: which trials' time series the History keeps (:class:`~replearn.runs.history.Keep`:
            'first-best-last', the default, or 'all'); the figures of every trial are kept.

    Returns:
        The History of every trial; its ``status`` says how the run ended.

    Raises:
        DivergenceError: with the History of the finished trials as its ``history`` (status
            DIVERGED).
        RunInterrupted: on Ctrl-C or SIGTERM, with the History of the finished trials as its
            ``history`` (status INTERRUPTED).
    """
    if isinstance(reference, Trajectory):
        reference = Reference(reference)
    trajectory, force = reference.trajectory, reference.force
    if isinstance(trials, bool) or not isinstance(trials, int | np.integer) or trials < 1:
        raise ReplearnError(f"trials must be >= 1 (a whole number); got {trials!r}.")
    whole = isinstance(known_delay, int | np.integer) and not isinstance(known_delay, bool)
    if not whole or known_delay < 0:
        raise ReplearnError(f"known_delay is a whole number of samples >= 0; got {known_delay!r}.")
    if not 0 <= payload_variation < 1:
        raise ReplearnError(
            f"payload_variation is a fraction in [0, 1) (0.1 for 10 %); got {payload_variation}."
        )
    # A rigid law on another plant runs inside that plant's adapter; a law no adapter
    # carries there is refused with the reason (replearn.controllers.adapters).
    controller = adapt(controller, plant)
    trajectory.check_fits(plant.robot)
    keep = keep_of(keep)
    rng = np.random.default_rng(seed)
    settings = settings or TrialSettings()
    spec = plant.spec if knowledge is None else knowledge
    controller.reset(Task(reference.delayed(known_delay), model, spec))
    if prepare is not None:
        prepare(controller)
    history = History(
        Resolved.of(plant, controller.name, reference, model), keep=keep, true_robot=plant.robot
    )
    supervisor = supervisor_for(supervise, settings.noise is not None or payload_variation > 0)
    if supervisor is not None:
        supervisor.start(controller, trajectory.steps, history.annotations)
    base = plant.robot
    last_joint = base.model.frames[base.ee_frame_id].parentJoint
    last_mass = base.model.inertias[last_joint].mass
    try:
        for k in range(1, trials + 1):
            if payload_variation and k > 1:
                # Scale the last body rather than add or remove a point mass at the tool: a
                # lighter part must not leave an impossible inertia behind (compact end links).
                change = payload_variation * rng.uniform(-1.0, 1.0)
                factors = [1.0] * (base.model.njoints - 1)
                factors[last_joint - 1] = 1.0 + change
                scaled = base.with_bodies_scaled(factors, f"{base.name}{change:+.1%}")
                plant = plant.with_robot(scaled)
                extra = change * last_mass
            try:
                trial = run_trial(plant, controller, trajectory, k, settings, rng, force)
            except DivergenceError as exc:
                if supervisor is None or not supervisor.diverged(exc, k):
                    raise
                continue  # learning stopped; the next trial runs on the best memory
            if payload_variation:
                trial.figures["payload_change_kg"] = 0.0 if k == 1 else float(extra)
            summary = history.add(trial)
            if progress is not None:
                progress(k, trials, summary.metrics())
            learns = supervisor is None or supervisor.review(trial, summary.metrics())
            if stop_rms is not None and summary.rms_error < stop_rms:
                history.end(RunStatus.STOPPED, "RMS error below stop_rms")
                break  # before learning: nothing would use what the controller learns now
            if k == trials:
                history.end(RunStatus.COMPLETE)
            if on_trial is not None:
                on_trial(history)
            if k < trials and learns:
                try:
                    controller.learn(trial.as_told(known_delay))
                except (np.linalg.LinAlgError, ArithmeticError) as exc:
                    # a numerical failure of the update stops learning, not the robot
                    if supervisor is None or not supervisor.update_failed(exc, k):
                        raise DivergenceError(
                            f"{controller.name}'s update after trial {k} failed "
                            f"({type(exc).__name__}: {exc}); the trials so far are kept; "
                            "a supervised run (--supervise on) goes back to its best memory"
                        ) from exc
                    continue
                if supervisor is not None:
                    supervisor.learnt(trial)
        if history.status is RunStatus.RUNNING:  # the last trial diverged; the run went on
            history.end(RunStatus.COMPLETE)
            if on_trial is not None:
                on_trial(history)
    except DivergenceError as exc:
        history.end(RunStatus.DIVERGED, str(exc))
        exc.history = history
        raise
    except KeyboardInterrupt as exc:
        history.end(RunStatus.INTERRUPTED)
        raise RunInterrupted(history, exc) from exc
    if on_trial is not None and history.status is RunStatus.STOPPED:
        on_trial(history)
    return history
