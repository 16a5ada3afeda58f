"""``replearn.run``: one :class:`~replearn.runs.config.RunConfig` run, returning its History."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from replearn.controllers.memory import load_into, matching_memory
from replearn.controllers.registry import controller_class, make_controller
from replearn.errors import ReplearnError
from replearn.fileio import did_you_mean
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.motion.limits import check_motion
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory
from replearn.options import python_value
from replearn.runs.best_files import BestFiles, write_outputs
from replearn.runs.built import Built
from replearn.runs.config import DEFAULT_CONTROLLER, DEFAULT_ROBOT, RunConfig
from replearn.runs.history import History, RunInterrupted
from replearn.runs.loop import OnTrial, Progress, learn
from replearn.runs.outputs import OutputError, refuse_clashes
from replearn.runs.realistic import differences, true_plant
from replearn.runs.simulate import DivergenceError, MeasurementNoise, TrialSettings
from replearn.runs.supervisor import Supervisor
from replearn.scenarios import PLANT_KEYS

if TYPE_CHECKING:
    from replearn.controllers.base import Controller

__all__ = ["DEFAULT_CONTROLLER", "DEFAULT_ROBOT", "config_of", "run"]

#: what replearn.run takes beside the config's fields: the files a run writes (execute).
_OUTPUTS = ("save_memory", "export_feedforward", "save_last")

#: how a Trajectory given from Python is named in the config's ``trajectory``: its arrays
#: are not in the JSON, so such a config cannot be rerun alone (save it as NPZ, --motion).
PYTHON_MOTION = "python:"


def config_of(robot: str | Path | Robot | RunConfig | None = None, **fields: Any) -> RunConfig:
    """The RunConfig that :func:`run` runs for the same arguments (a Robot gives its name).

    Raises:
        ReplearnError: an unknown field or a bad value, in one line.
    """
    known = {f.name for f in dataclasses.fields(RunConfig)} | set(PLANT_KEYS)
    known |= set(_OUTPUTS)
    fields = {k: v for k, v in fields.items() if k not in _OUTPUTS}
    for name in fields:
        if name not in known:
            raise ReplearnError(
                f"replearn.run has no argument {name}.{did_you_mean(name, known)} It takes "
                f"{', '.join(sorted(known))}, progress and on_trial."
            )
    fields = {name: python_value(value) for name, value in fields.items()}
    for name, value in fields.items():
        _refuse_text_for_numbers(name, value)
    if isinstance(robot, RunConfig):
        return robot.with_changes(**fields)
    if isinstance(robot, Robot):
        fields["robot"] = robot.name
    elif robot is not None:
        if not isinstance(robot, str | Path):
            raise ReplearnError(
                f"robot is a name, a URDF path or a Robot; got {type(robot).__name__}."
            )
        fields["robot"] = str(robot)
    if isinstance(fields.get("model"), Robot):
        fields["model"] = fields["model"].name
    if isinstance(fields.get("trajectory"), Trajectory):
        traj = fields["trajectory"]
        # Recorded by name: the arrays are not in the JSON (see PYTHON_MOTION).
        fields["trajectory"] = f"{PYTHON_MOTION}{traj.name}"
        fields.setdefault("dt", traj.dt)
    if isinstance(fields.get("lock"), list):
        fields["lock"] = tuple(fields["lock"])
    return RunConfig().with_changes(**fields)


def _refuse_text_for_numbers(name: str, value: Any) -> None:
    """From Python a number is a number: ``trials='3'`` is refused, not read."""
    kinds = {f.name: f.metadata.get("kind") for f in dataclasses.fields(RunConfig)}
    if isinstance(value, str) and kinds.get(name) in ("number", "integer", "switch"):
        what = "on or off (a bool)" if kinds[name] == "switch" else "a number"
        raise ReplearnError(f"replearn.run: {name} is {what}, not the text {value!r}.")


def run(
    robot: str | Path | Robot | RunConfig | None = None,
    /,
    *,
    progress: Progress | None = None,
    on_trial: OnTrial | None = None,
    **fields: Any,
) -> History:
    """Drive a robot through the same motion trial after trial while a controller learns.

    Args:
        robot: a :class:`~replearn.runs.config.RunConfig`, or the robot (a URDF path, a name in
            the thesis arms, an example-robot-data name, or a Robot) with the config's
            fields by keyword: ``run("panda", controller="pd-feedforward", trials=10,
            model_error=0.2, gains={"beta": 0.5})``. ``flexible``, ``constraint``, ``wall``
            and ``force`` give the plant (:class:`~replearn.runs.config.PlantConfig`); ``model``
            may also be a Robot. None is the default robot.
        progress: called after each trial with (trial, trials, figures).
        on_trial: called with the History after each finished trial.
        **fields: the config's fields (:class:`~replearn.runs.config.RunConfig`).

    Returns:
        The History, with the config that made it (``history.config``).
    """
    if "robot" in fields:
        if robot is not None:
            raise ReplearnError(
                "replearn.run: the robot is given twice (first and as robot=); give it once."
            )
        robot = fields.pop("robot")
    robot_object = robot if isinstance(robot, Robot) else None
    model_object = fields.get("model") if isinstance(fields.get("model"), Robot) else None
    traj = fields.get("trajectory")
    trajectory_object = traj if isinstance(traj, Trajectory) else None
    outputs = {k: fields.pop(k) for k in _OUTPUTS if k in fields}
    config = config_of(robot, **fields)
    return execute(
        config,
        robot=robot_object,
        model=model_object,
        trajectory=trajectory_object,
        progress=progress,
        on_trial=on_trial,
        **outputs,
    )


def noise_defaults(law: type[Controller]) -> dict[str, Any]:
    """The options a law gets when the run has sensor noise and the user did not set them.

    ``Options.noise_defaults`` where the law's options say (norm-optimal: the Q-filter at the
    loop's cutoff and s = 1, :mod:`replearn.controllers.norm_optimal`); else ``qfilter=auto``
    (the loop's cutoff, :mod:`replearn.controllers.qfilter`) for a law that has a ``qfilter``
    option.
    """
    options = law.Options
    given = getattr(options, "noise_defaults", None)
    if given is not None:
        return dict(given)
    return {"qfilter": None} if "qfilter" in options.names() else {}


def build(
    config: RunConfig,
    *,
    robot: Robot | None = None,
    model: Robot | None = None,
    trajectory: Trajectory | None = None,
) -> Built:
    """The plant, the law, the reference and the nominal model of a RunConfig.

    Shared by :func:`execute`, ``replearn check`` and ``replearn learn``. With ``noise`` on,
    a law gets its :func:`noise_defaults` for the options it was not given: the law cannot
    see the noise itself.
    """
    true_robot = robot or load_robot(
        config.robot, lock=config.lock, lock_gripper=config.lock_gripper
    )
    motion, notes = user_motion(config, true_robot, trajectory)
    setup = config.plant.build(
        true_robot,
        trajectory="default" if motion is not None else config.trajectory,
        duration=config.duration,
        dt=config.dt,
    )
    if motion is not None:
        if config.plant.kind != "rigid":
            raise ReplearnError(
                "--motion is a joint motion for the rigid plant; surfaces and walls make "
                "their own motion (drop --motion or the surface)."
            )
        setup = dataclasses.replace(setup, reference=Reference(motion))
    samples = setup.trajectory.t.size
    if samples > config.max_samples:
        raise ReplearnError(
            f"run: the motion has {samples} samples per trial, above the cap of "
            f"{config.max_samples}; use a larger dt or raise max_samples (--max-samples)."
        )
    if config.model is None and model is None:
        nominal = setup.plant.robot.nominal(config.model_error)
    else:
        nominal = model or load_robot(
            str(config.model), lock=config.lock, lock_gripper=config.lock_gripper
        )
        if nominal.dof != true_robot.dof:
            raise ReplearnError(
                f"the model {nominal.name} has {nominal.dof} joints but {true_robot.name} has "
                f"{true_robot.dof}; give a model of the same robot."
            )
    if motion is not None:
        check_motion(setup.trajectory, true_robot, nominal)
    plant = setup.plant
    if config.simulator == "mujoco":
        from replearn.plants.mujoco import MujocoPlant

        if config.payload or config.payload_variation:
            raise ReplearnError(
                "--plant mujoco simulates the URDF as it is; payloads are the Pinocchio "
                "plant's (drop --payload / --payload-variation)."
            )
        plant = MujocoPlant(true_robot)
    elif config.friction:
        from replearn.plants.friction import FrictionPlant

        plant = FrictionPlant(true_robot)
    # The true robot's differences from its URDF (the model above never sees them).
    plant = true_plant(plant, config)
    if config.payload:
        plant = plant.with_robot(plant.robot.with_payload(config.payload))
    gains = dict(config.gains)
    if config.noise:
        for name, value in noise_defaults(controller_class(config.controller, setup.plant)).items():
            gains.setdefault(name, value)
    law = make_controller(config.controller, setup.plant, **gains)
    return Built(plant, law, setup.reference, nominal, true_robot, notes, config.known_delay)


def execute(
    config: RunConfig,
    *,
    robot: Robot | None = None,
    model: Robot | None = None,
    progress: Progress | None = None,
    on_trial: OnTrial | None = None,
    on_check: Callable[[str], None] | None = None,
    trajectory: Trajectory | None = None,
    save_memory: str | Path | None = None,
    export_feedforward: str | Path | None = None,
    save_last: bool = False,
) -> History:
    """Run a RunConfig (``robot``/``model``/``trajectory``: objects that stand for its names).

    ``on_check``: called with :func:`replearn.runs.check.check`'s one line before the first trial
    when the law is checkable (``replearn run`` prints it); a predicted divergence is also
    a ReplearnWarning then. ``save_memory``: write to this NPZ the memory the best trial
    (lowest RMS error) ran on, or with ``save_last`` the law's memory after the last trial
    (and its update from that trial); ``export_feedforward``: that memory's feedforward as
    CSV (the best trial's, or the next trial's). Both are also written while the run runs,
    each time a trial becomes the best (at most every few seconds:
    :class:`~replearn.runs.best_files.BestFiles`), so a run killed outright leaves a good
    memory. Nothing non-finite, and no table beyond the robot's effort limits, is written.
    """
    refuse_clashes(
        {"save_memory": save_memory, "export_feedforward": export_feedforward},
        config.input_files(),
    )
    built = build(config, robot=robot, model=model, trajectory=trajectory)
    plant, law, nominal, true_robot = built.plant, built.law, built.nominal, built.true_robot
    reference = built.reference
    if save_memory is not None and not law.keeps_memory:
        raise ReplearnError(
            f"controller '{law.name}' keeps no memory between trials, so there is nothing to "
            "save; drop --save-memory (save_memory) or choose a learning law."
        )
    if config.memory is not None:  # a memory of another run is refused before anything runs
        matching_memory(config.memory, law, true_robot, built.told.trajectory)
    if on_check is not None:
        _check_before(built, on_check, config.supervise)
    prepare = None
    if config.memory is not None:
        memory_path = config.memory

        def prepare(controller: Controller) -> None:
            load_into(memory_path, controller, true_robot, built.told.trajectory)

    settings = TrialSettings(
        integrator=config.integrator,
        saturate=config.saturate,
        noise=MeasurementNoise() if config.noise else None,
        initial_error=config.initial_error,
        measure_delay=config.measure_delay,
        command_delay=config.command_delay,
        resolution=config.encoder_resolution,
        compiled=config.compiled,
    )
    # Off, it only watches: the best trial's memory is still there for --save-memory.
    scattered = config.noise or config.payload_variation > 0  # trials that scatter by themselves
    supervisor = Supervisor(act=config.supervise, noise=scattered)

    kept = BestFiles(built, config, supervisor, save_memory, export_feedforward)

    def embed(history: History) -> None:
        describe(history, config, built)
        kept.trial()  # the best trial's memory on disk while the run runs
        if on_trial is not None:
            on_trial(history)

    try:
        history = learn(
            plant,
            law,
            reference,
            nominal,
            known_delay=config.known_delay,
            trials=config.trials,
            stop_rms=config.stop_rms,
            settings=settings,
            seed=config.seed,
            payload_variation=config.payload_variation,
            progress=progress,
            on_trial=embed,
            prepare=prepare,
            supervise=supervisor,
            keep=config.keep,
        )
    except (DivergenceError, RunInterrupted) as exc:
        if exc.history is not None:
            describe(exc.history, config, built)
            if len(exc.history) and (save_memory is not None or export_feedforward is not None):
                # the best trial's memory, even with save_last: the trial cut short may
                # have changed the law's memory part way (two-mode's S_hat within the trial)
                try:
                    exc.unwritten = write_outputs(  # type: ignore[union-attr]
                        exc.history, built, config, supervisor, False, save_memory,
                        export_feedforward, kept,
                    )  # fmt: skip
                except ReplearnError as refused:  # the stop is still what is said
                    exc.unwritten = [str(refused).rstrip(".")]  # type: ignore[union-attr]
        raise
    describe(history, config, built)
    if save_memory is not None or export_feedforward is not None:
        failed = write_outputs(
            history, built, config, supervisor, save_last, save_memory, export_feedforward, kept
        )
        if failed:
            error = OutputError(
                f"the {len(history)} trial(s) ran, but could not write {' or '.join(failed)}; "
                "run again with a writable path (the trials are in exc.history)."
            )
            error.history, error.failed = history, failed
            raise error
    return history


def _check_before(built: Built, on_check: Callable[[str], None], supervised: bool) -> None:
    """The fast check's line (or why there is none), and a warning when it predicts divergence.

    A predicted divergence does not change the gains: the prediction is of the nominal model;
    a supervised run (``supervised``) acts on the trials themselves, and the warning says so.
    """
    import warnings

    from replearn.errors import ReplearnWarning
    from replearn.runs.check import check

    try:
        result = check(built.plant, built.law, built.told.trajectory, built.nominal)
    except (ReplearnError, np.linalg.LinAlgError):
        # options the task refuses (the loop says so at once) or a plant the trial model
        # cannot linearise: no prediction, the run goes on
        return
    on_check(f"check: {result.report(supervised)}")
    if not result.checkable:
        return
    if result.verdict == "diverges":
        then = (
            "the run is supervised: a trial that gets worse sends it back to the best trial's "
            "memory with the learning gain lowered (--supervise off: the law as given)"
            if supervised
            else "the run is not supervised (--supervise off): the law runs as given"
        )
        warnings.warn(
            f"the trial model predicts that {result.law} diverges with these gains "
            f"(spectral radius {result.radius:.4g}); {then}; `replearn check` says more.",
            ReplearnWarning,
            stacklevel=3,
        )


def user_motion(
    config: RunConfig, robot: Robot, trajectory: Trajectory | None
) -> tuple[Trajectory | None, str | None]:
    """The motion of ``--motion`` or a Trajectory from Python, on ``config.dt``; else None.

    Returns:
        (the motion, a note on how it was read) or (None, None) for a named trajectory.

    Raises:
        ReplearnError: a Python motion asked for from the JSON alone, or a bad file.
    """
    if config.motion is not None:
        from replearn.motion.files import read_motion

        motion, how = read_motion(config.motion, robot, config.dt, max_samples=config.max_samples)
        return motion, how.line()
    if trajectory is None:
        if config.trajectory.startswith(PYTHON_MOTION):
            raise ReplearnError(
                f"this run's motion '{config.trajectory[len(PYTHON_MOTION) :]}' was a "
                "Trajectory given from Python; it cannot be rerun from the JSON alone. Pass "
                "the Trajectory again (replearn.run(..., trajectory=...)) or save it as NPZ "
                "(t, q, v, a) and give it as --motion."
            )
        return None, None
    if abs(trajectory.dt - config.dt) > 1e-12 * config.dt:
        from replearn.motion.files import resample

        trajectory = resample(trajectory, config.dt)
    if config.duration is not None:
        raise ReplearnError("a Trajectory given from Python has its own length; drop duration.")
    note = (
        "a Trajectory given from Python: recorded by name only, not rerunnable from the JSON alone"
    )
    return trajectory, note


def describe(history: History, config: RunConfig, built: Built) -> None:
    """The config that made the run, and what its defaults became, into its History."""
    history.config = config
    history.resolved = dataclasses.replace(
        history.resolved,
        robot=built.true_robot.name,  # the URDF's; how the true one differs: differences
        differences=differences(config),
        model=built.nominal.name,
        source=built.true_robot.source,
        locked=built.true_robot.auto_locked,
        motion_notes=built.notes,
        plant_notes=built.plant.simulates,
    )
