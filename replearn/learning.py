"""Trial after trial: the repetitive operational mode."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from replearn.controllers.base import Controller, Task
from replearn.errors import ReplearnError
from replearn.history import History
from replearn.plants.base import Plant
from replearn.robot import Robot
from replearn.simulate import TrialSettings, run_trial
from replearn.trajectory import Trajectory

Progress = Callable[[int, int, dict[str, float]], None]


def learn(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    model: Robot,
    *,
    trials: int = 10,
    stop_rms: float | None = None,
    settings: TrialSettings | None = None,
    seed: int = 0,
    payload_variation: float = 0.0,
    force: np.ndarray | None = None,
    info: dict[str, Any] | None = None,
    progress: Progress | None = None,
) -> History:
    """Repeat the task: reset the controller, then run trials and let it learn after each.

    Args:
        plant: the true system.
        controller: the law; it is reset here, so a controller can be reused.
        trajectory: the desired motion, the same every trial.
        model: the nominal robot the controller is given.
        trials: how many trials at most (>= 1).
        stop_rms: stop early once a trial's RMS position error is below this (rad).
        settings: integrator, saturation, noise, initial-state error.
        seed: seeds the generator of noise and payload draws.
        payload_variation: from trial 2 on, the mass and inertia of the true plant's last
            body (with what it carries) change by this fraction times a draw in [-1, 1]
            (ch. 8's "10 % payload variation"); the controller is not told.
        force: desired contact force per sample (N), (steps + 1, m), where there is one.
        info: handed to the controller in its Task (what it may know of the plant).
        progress: called after each trial with (trial, trials, its figures).

    Returns:
        The History of every trial.
    """
    if trials < 1:
        raise ReplearnError(f"trials must be >= 1; got {trials}.")
    if not 0 <= payload_variation < 1:
        raise ReplearnError(
            f"payload_variation is a fraction in [0, 1) (0.1 for 10 %); got {payload_variation}."
        )
    if plant.kind not in controller.plants:
        raise ReplearnError(
            f"controller '{controller.name}' drives {', '.join(controller.plants)} plants, "
            f"not a {plant.kind} one; pick another controller (`replearn controllers`)."
        )
    trajectory.check_fits(plant.robot)
    rng = np.random.default_rng(seed)
    settings = settings or TrialSettings()
    controller.reset(Task(trajectory, model, force, dict(info or {})))
    history = History(
        robot=plant.robot.name,
        dof=plant.dof,
        controller=controller.name,
        dt=trajectory.dt,
        duration=trajectory.duration,
        info={"plant": plant.kind, "trajectory": trajectory.name, "seed": seed},
        true_robot=plant.robot,
    )
    if info and "force_axes" in info:
        # The world directions of the measured force components, for drawing arrows.
        history.info["force_axes"] = np.asarray(info["force_axes"], float).tolist()
    base = plant.robot
    last_joint = base.model.frames[base.ee_frame_id].parentJoint
    last_mass = base.model.inertias[last_joint].mass
    for k in range(1, trials + 1):
        if payload_variation and k > 1:
            # Scale the last body rather than add or remove a point mass at the tool: a
            # lighter part must not leave an impossible inertia behind (compact end links).
            change = payload_variation * rng.uniform(-1.0, 1.0)
            factors = np.ones(base.model.njoints - 1)
            factors[last_joint - 1] = 1.0 + change
            plant = plant.with_robot(base.with_bodies_scaled(factors, f"{base.name}{change:+.1%}"))
            extra = change * last_mass
        trial = run_trial(plant, controller, trajectory, k, settings, rng, force)
        if payload_variation:
            trial.extras.setdefault("summary", {})["payload_change_kg"] = (
                0.0 if k == 1 else float(extra)
            )
        history.trials.append(trial)
        metrics = trial.metrics()
        if progress is not None:
            progress(k, trials, metrics)
        if stop_rms is not None and metrics["rms_error"] < stop_rms:
            break  # before learning: nothing would use what the controller learns now
        if k < trials:
            controller.learn(trial)
    return history
