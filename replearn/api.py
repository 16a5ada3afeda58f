"""``replearn.run``: the command line's ``run`` from Python, returning the History."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from replearn.controllers.registry import make_controller
from replearn.errors import ReplearnError
from replearn.history import History
from replearn.learning import Progress, learn
from replearn.loading import load_robot
from replearn.robot import Robot
from replearn.setup import make_setup
from replearn.simulate import MeasurementNoise, TrialSettings

DEFAULT_ROBOT = "two_link_ch4"
DEFAULT_CONTROLLER = "two-mode"


def run(
    robot: str | Path | Robot = DEFAULT_ROBOT,
    *,
    controller: str = DEFAULT_CONTROLLER,
    trajectory: str = "auto",
    trials: int = 10,
    duration: float | None = None,
    dt: float = 1e-3,
    model_error: float = 0.2,
    model: str | Path | Robot | None = None,
    payload: float = 0.0,
    payload_variation: float = 0.0,
    noise: bool | MeasurementNoise = False,
    seed: int = 0,
    integrator: str = "rk4",
    saturate: bool = True,
    initial_error: float = 0.0,
    stop_rms: float | None = None,
    gains: dict[str, Any] | None = None,
    lock: tuple[str, ...] = (),
    flexible: str | None = None,
    constraint: str | None = None,
    wall: str | None = None,
    force: float | None = None,
    progress: Progress | None = None,
) -> History:
    """Drive a robot through the same motion trial after trial while a controller learns.

    Args:
        robot: a URDF path, a name in robots/, an example-robot-data name, or a Robot.
        controller: a name of ``replearn controllers``.
        trajectory: 'auto', 'default' or a thesis trajectory ('ch4', 'ch6', 'ch8', 'ch10').
        trials: number of trials.
        duration: trial length, s (None: the trajectory's own, 2 s for 'default').
        dt: sample time, s.
        model_error: relative error of the controller's model (masses and inertias).
        model: the controller's model as a robot of its own (e.g. ``two_link_ch8_nominal``,
            the thesis's ch. 8 model); it replaces ``model_error``.
        payload: kg carried by the true robot at its end effector, unknown to the model.
        payload_variation: fraction of the last body's mass by which the true payload changes
            from one trial to the next (ch. 8).
        noise: True for the thesis's 5 % position / 10 % velocity sensor noise, or a
            MeasurementNoise.
        seed: seeds noise and payload draws.
        integrator: 'rk4' or 'euler'.
        saturate: clip commands at the URDF's effort limits.
        initial_error: rad added to every joint's start (0 is the ILC reset assumption).
        stop_rms: stop once a trial's RMS position error (rad) is below this.
        gains: controller options by name, e.g. ``{"kp": [100, 50], "beta": 0.5}``.
        lock: joints to lock.
        flexible: ``K[,J]``: flexible joints (:func:`replearn.setup.make_setup`).
        constraint: a surface the end effector stays on, e.g. ``plane:z=0.30``.
        wall: a compliant surface the end effector presses on (ch. 9).
        force: desired contact force on the surface, N.
        progress: called after each trial with (trial, trials, figures).
    """
    true_robot = robot if isinstance(robot, Robot) else load_robot(robot, lock=lock)
    if payload < 0:
        raise ReplearnError(f"payload must be >= 0 kg; got {payload}.")
    setup = make_setup(
        true_robot,
        trajectory=trajectory,
        duration=duration,
        dt=dt,
        flexible=flexible,
        constraint=constraint,
        wall=wall,
        force=force,
    )
    if model is None:
        nominal = setup.plant.robot.nominal(model_error)
    else:
        nominal = model if isinstance(model, Robot) else load_robot(model, lock=lock)
        if nominal.dof != true_robot.dof:
            raise ReplearnError(
                f"the model {nominal.name} has {nominal.dof} joints but {true_robot.name} has "
                f"{true_robot.dof}; give a model of the same robot."
            )
    plant = (
        setup.plant.with_robot(setup.plant.robot.with_payload(payload)) if payload else setup.plant
    )
    law = make_controller(controller, setup.plant.kind, **(gains or {}))
    if noise is True:
        noise = MeasurementNoise()
    settings = TrialSettings(
        integrator=integrator,
        saturate=saturate,
        noise=noise or None,
        initial_error=initial_error,
    )
    history = learn(
        plant,
        law,
        setup.trajectory,
        nominal,
        trials=trials,
        stop_rms=stop_rms,
        settings=settings,
        seed=seed,
        payload_variation=payload_variation,
        force=setup.force,
        info=setup.info,
        progress=progress,
    )
    history.info.update(
        {
            "model_error": model_error if model is None else None,
            "model": nominal.name,
            "payload": payload,
            "noise": bool(noise),
            "integrator": integrator,
            "source": true_robot.source,
        }
    )
    return history
