"""One trial: the plant from the desired start, the command held over each sample."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from replearn.controllers.base import Controller
from replearn.core.trial import Trial
from replearn.errors import ReplearnError
from replearn.motion.trajectory import Trajectory
from replearn.plants.base import Measurement, Plant
from replearn.plants.integrators import integrator, split

if TYPE_CHECKING:
    from replearn.runs.history import History


class DivergenceError(ReplearnError):
    """A trial blew up (NaN or an absurd state); the message names trial, time and joint.

    Attributes:
        history: the History of the trials finished before it (status DIVERGED), where the
            trial ran in a run (:func:`replearn.runs.loop.learn`); None from
            :func:`run_trial` alone.
    """

    history: History | None = None


@dataclass(frozen=True)
class MeasurementNoise:
    """Gaussian sensor noise, relative as in the thesis's ch. 8 (5 % position, 10 % velocity).

    The standard deviation on joint j is ``position`` times the RMS over the trial of the
    desired position of joint j (``velocity`` times that of the desired velocity); relative to
    the motion, not to the instantaneous value, which passes through zero.
    """

    position: float = 0.05
    velocity: float = 0.10

    def __post_init__(self) -> None:
        if not (self.position >= 0 and self.velocity >= 0):
            raise ReplearnError(
                f"noise fractions must be >= 0; got position {self.position}, "
                f"velocity {self.velocity} (0.05 means 5 %)."
            )


@dataclass(frozen=True)
class TrialSettings:
    """How a trial is run.

    Attributes:
        integrator: 'rk4' (default) or 'euler' (semi-implicit).
        saturate: clip the command at the URDF's effort limits (where it has them).
        noise: sensor noise, or None.
        initial_error: added to the desired initial position (rad), scalar or per joint;
            0 is the ILC reset x_k(0) = x_d(0).
        divergence_limit: a |state| above this (rad, rad/s) ends the trial with an error.
        measure_delay: the controller reads at sample i what the sensors read at sample
            i - k (the first reading before that), whole samples; a law told of it is given
            the motion that late (``known_delay`` of :func:`replearn.runs.loop.learn`).
        command_delay: the command of sample i reaches the plant at sample i + k (the first
            command before that), whole samples; the trial records the commands as sent.
        resolution: measured positions rounded to a multiple of this (rad or m; 0: exact),
            after the noise; velocities are not rounded.
        compiled: 'auto' (default): the whole trial in one compiled call
            (:mod:`replearn.runs.compiled`) where that is this loop to the bit and the
            library can be had (else it says why once); 'on': wherever the law declares its
            command as a table (an error where it cannot); 'off': always this loop.
    """

    integrator: str = "rk4"
    saturate: bool = True
    noise: MeasurementNoise | None = None
    initial_error: float | tuple[float, ...] = 0.0
    divergence_limit: float = 1e4
    measure_delay: int = 0
    command_delay: int = 0
    resolution: float = 0.0
    compiled: str = "auto"

    def __post_init__(self) -> None:
        integrator(self.integrator)  # fails early on an unknown name
        if self.compiled not in ("auto", "on", "off"):
            raise ReplearnError(f"compiled is 'auto', 'on' or 'off'; got {self.compiled!r}.")
        for name in ("measure_delay", "command_delay"):
            k = getattr(self, name)
            if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0:
                raise ReplearnError(f"{name} is a whole number of samples >= 0; got {k!r}.")
        if not (np.isfinite(self.resolution) and self.resolution >= 0):
            raise ReplearnError(f"resolution must be finite and >= 0 (rad); got {self.resolution}.")
        if not np.all(np.isfinite(np.asarray(self.initial_error, float))):
            raise ReplearnError(f"initial_error must be finite (rad); got {self.initial_error}.")


def delays(settings: TrialSettings, steps: int, dt: float) -> tuple[int, int]:
    """(measure_delay, command_delay) in samples, each checked shorter than the trial.

    Raises:
        ReplearnError: a delay of ``steps`` samples or more (the signal would never arrive).
    """
    late = settings.measure_delay, settings.command_delay
    for name, k in zip(("measure_delay", "command_delay"), late, strict=True):
        if k >= steps:
            raise ReplearnError(
                f"{name} {k} samples is not shorter than the trial ({steps} steps of {dt:g} s):"
                " the delayed signal would never arrive; give a few samples or a longer trial."
            )
    return late


def run_trial(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    index: int = 1,
    settings: TrialSettings | None = None,
    rng: np.random.Generator | None = None,
    force_desired: np.ndarray | None = None,
) -> Trial:
    """Run one trial and return its time series.

    The controller is asked for a command at t_0..t_{N-1} from what the sensors read; the
    command (saturated at the effort limits if ``settings.saturate``) is held while the plant
    is integrated over the step.

    Raises:
        DivergenceError: the state became NaN or absurd.
    """
    settings = settings or TrialSettings()
    rng = rng if rng is not None else np.random.default_rng(0)
    step = integrator(settings.integrator)
    if hasattr(plant, "advance"):  # a plant that steps itself (MuJoCo's own RK4)
        step = type(plant).advance
    n, N, dt = plant.dof, trajectory.steps, trajectory.dt
    parts = plant.substeps(dt) if hasattr(plant, "substeps") else 1
    if parts > 1:  # a spring mode too fast for one step: the held command over equal parts
        step = split(step, parts)
    initial_error = np.asarray(settings.initial_error, float)
    if initial_error.shape not in ((), (n,)):
        raise ReplearnError(
            f"initial_error needs one value per joint ({n}) or a single value; got "
            f"{initial_error.size} values."
        )
    q0 = trajectory.q[0] + initial_error
    x = plant.initial_state(q0, trajectory.v[0].copy(), trajectory.a[0].copy())
    limits = plant.robot.limits
    effort = limits.effort if settings.saturate and limits.has_effort else None
    least = None if effort is None else -effort
    noise = settings.noise
    if noise is not None:
        sigma_q = noise.position * np.sqrt(np.mean(trajectory.q**2, axis=0))
        sigma_v = noise.velocity * np.sqrt(np.mean(trajectory.v**2, axis=0))

    resolution = settings.resolution
    # The sensors' readings k samples late, the commands k samples late: queues of k + 1.
    late = delays(settings, N, dt)
    readings: deque[Measurement] | None = deque(maxlen=late[0] + 1) if late[0] else None
    sent: deque[np.ndarray] | None = deque(maxlen=late[1] + 1) if late[1] else None
    sensed = noise is not None or readings is not None or resolution > 0

    q, v = np.empty((N + 1, n)), np.empty((N + 1, n))
    # Sensors that read the true state: it is copied once at the end, not per step.
    qm, vm = (np.empty((N + 1, n)), np.empty((N + 1, n))) if sensed else (q, v)
    u_all, fb_all, ff_all = np.empty((N, n)), np.empty((N, n)), np.empty((N, n))
    motor_q: np.ndarray | None = None
    motor_v: np.ndarray | None = None
    force: np.ndarray | None = None
    u = np.zeros(n)
    limit = settings.divergence_limit
    limit2 = limit * limit
    controller.start_trial(index)
    steps = range(N + 1)
    if settings.compiled != "off":
        from replearn.runs.compiled import compiled_trial

        done = compiled_trial(plant, controller, trajectory, settings, x, effort)
        if done is not None:  # the loop below ran in one compiled call
            steps = range(0)
            q, v, u_all, fb_all, ff_all = done.q, done.v, done.u, done.u_feedback, done.u_ff
            qm, vm = q, v
            if done.diverged_at is not None:
                _diverged(plant, done.state, index, trajectory.t[done.diverged_at + 1])
    for i in steps:
        y = plant.measure(x, u)
        q[i], v[i] = y.q, y.v
        if noise is not None:
            y = y._replace(
                q=y.q + sigma_q * rng.standard_normal(n), v=y.v + sigma_v * rng.standard_normal(n)
            )
        if resolution > 0:  # an encoder's count
            y = y._replace(q=resolution * np.round(y.q / resolution))
        if readings is not None:
            readings.append(y)
            y = readings[0]
        if sensed:
            qm[i], vm[i] = y.q, y.v
        if y.motor_q is not None:
            if motor_q is None or motor_v is None:
                motor_q, motor_v = np.empty((N + 1, n)), np.empty((N + 1, n))
            motor_q[i], motor_v[i] = y.motor_q, y.motor_v
        if y.force is not None:
            if force is None:
                force = np.empty((N + 1, y.force.size))
            force[i] = y.force
        if i == N:
            break
        fb, ff = controller.command(i, y)
        u = fb + ff
        if effort is not None and least is not None:  # clip always; counted after the loop
            u = np.minimum(np.maximum(u, least), effort)
        fb_all[i], ff_all[i], u_all[i] = fb, ff, u
        if sent is not None:
            sent.append(u)
            u = sent[0]
        x = plant.project(step(plant, x, u, dt))
        # x.x < limit^2 implies max|x| < limit (and is False for NaN): a cheap first test.
        if not x.dot(x) < limit2 and not np.abs(x).max() < limit:
            _diverged(plant, x, index, trajectory.t[i + 1])
    saturated = 0 if effort is None else clipped_steps(fb_all + ff_all, effort)
    trial = Trial(
        index=index,
        desired=trajectory,
        q=q,
        v=v,
        q_measured=qm if sensed else q.copy(),
        v_measured=vm if sensed else v.copy(),
        u=u_all,
        u_feedback=fb_all,
        u_feedforward=ff_all,
        saturated_steps=saturated,
        motor_q=motor_q,
        motor_v=motor_v,
        force=force,
        force_desired=force_desired,
        record=controller.record(),
    )
    return trial


def clipped_steps(command: np.ndarray, effort: np.ndarray) -> int:
    """Steps of a (N, dof) command in which some joint asks more than its effort limit."""
    return int(np.count_nonzero((np.abs(command) > effort).any(axis=1)))


def _diverged(plant: Plant, x: np.ndarray, index: int, t: float) -> None:
    bad = np.flatnonzero(~(np.abs(x) < 1e300) | (np.abs(x) == np.abs(x).max()))
    k = int(bad[0]) if bad.size else 0
    # x is (positions, velocities) of equal halves; a half longer than dof also holds motor
    # states (flexible joints: q, theta, q', theta').
    n, half = plant.dof, x.size // 2
    joint = plant.robot.joint_names[k % n]
    what = "velocity" if k >= half else "position"
    if k % half >= n:
        what = f"motor {what}"
    raise DivergenceError(
        f"trial {index} diverged at t = {t:.4f} s: joint '{joint}' {what} reached {x[k]:.3g}. "
        "Lower the gains or the learning rate, shorten dt, or check the model error."
    )
