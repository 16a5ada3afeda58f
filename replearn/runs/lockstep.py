"""One trial of many runs in lockstep: :func:`replearn.runs.simulate.run_trial` over a batch.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.runs.batch).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.controllers.base import BatchCommand, Controller, rows
from replearn.core.trial import Trial
from replearn.motion.reference import Reference
from replearn.plants.base import Measurement, Plant
from replearn.plants.integrators import Step, integrator, split
from replearn.plants.rigid import CONVENTION, RigidPlant
from replearn.runs.simulate import (
    DivergenceError,
    MeasurementNoise,
    TrialSettings,
    _diverged,
    clipped_steps,
    delays,
)

Derivative = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Lane:
    """What the lockstep trial needs of one run: its plant, law, reference and generator.

    ``error``: set to the run's DivergenceError when its trial diverges.
    """

    plant: Plant
    law: Controller
    reference: Reference
    rng: np.random.Generator
    noise: bool
    error: BaseException | None = None


def vectorised(plants: Sequence[Plant]) -> bool:
    """Whether the batch's dynamics is one (B, 2n) array (rigid plants with q of size dof)."""
    return all(type(p) is RigidPlant and p.robot.model.nq == p.dof for p in plants)


def lockstep_trial(
    lanes: Sequence[Lane], index: int, settings: TrialSettings, dynamics: str
) -> list[Trial | None]:
    """run_trial for every lane at once; None for a lane whose trial diverged (error set).

    The sensors (noise, encoder rounding, delays), the command and the saturation are (B, n)
    arrays; the laws' commands come from :meth:`Controller.batched` per class of law. The
    plant: rigid plants step as one (B, 2n) state (``dynamics`` 'loop': pin.aba per run, the
    single runs' arithmetic; 'parallel': pin.abaInParallel); any other plant steps per run
    with its own integrator, projection and measurement, as in run_trial.
    """
    first = lanes[0]
    trajectory = first.reference.trajectory
    B, n, N, dt = len(lanes), first.plant.dof, trajectory.steps, trajectory.dt
    plants = [lane.plant for lane in lanes]
    vector = vectorised(plants)
    q0 = trajectory.q[0] + np.asarray(settings.initial_error, float)
    x0 = [p.initial_state(q0, trajectory.v[0].copy(), trajectory.a[0].copy()) for p in plants]
    xs = list(x0)
    X0 = np.stack(x0)
    x = X0.copy()
    # per run as run_trial: clip where saturating and the robot has effort limits (else inf)
    effort = np.full((B, n), np.inf)
    limited = [settings.saturate and p.robot.limits.has_effort for p in plants]
    for b, p in enumerate(plants):
        if limited[b]:
            effort[b] = p.robot.limits.effort
    clips = any(limited)
    least = -effort

    # Noise: each lane's generator draws (q, v) per sample as run_trial does; drawn for the
    # whole trial at once, which is the same stream.
    noisy = [lane.noise for lane in lanes]
    NQ = NV = None
    quiet = None if all(noisy) else ~np.asarray(noisy)[:, None]
    if any(noisy):
        noise = MeasurementNoise()
        sigma_q = noise.position * np.sqrt(np.mean(trajectory.q**2, axis=0))
        sigma_v = noise.velocity * np.sqrt(np.mean(trajectory.v**2, axis=0))
        NQ, NV = np.zeros((N + 1, B, n)), np.zeros((N + 1, B, n))
        for b, lane in enumerate(lanes):
            if noisy[b]:
                z = lane.rng.standard_normal((N + 1, 2, n))
                NQ[:, b] = sigma_q * z[:, 0]
                NV[:, b] = sigma_v * z[:, 1]
    resolution = settings.resolution
    late = delays(settings, N, dt)
    readings: deque[Measurement] | None = deque(maxlen=late[0] + 1) if late[0] else None
    sent: deque[np.ndarray] | None = deque(maxlen=late[1] + 1) if late[1] else None
    sensed = NQ is not None or readings is not None or resolution > 0

    if vector:
        advance = _stepper(plants, n, dynamics, settings, dt)
    steps = [_step_of(p, settings.integrator, dt) for p in plants]

    # Run-major (B, N + 1, n): each run's series is a contiguous block, handed to its Trial
    # as a view (no copy); the commands likewise (B, N, n).
    Q, V = np.empty((B, N + 1, n)), np.empty((B, N + 1, n))
    QM, VM = (np.empty((B, N + 1, n)), np.empty((B, N + 1, n))) if sensed else (Q, V)
    U, FB, FF = np.empty((B, N, n)), np.empty((B, N, n)), np.empty((B, N, n))
    extra: dict[str, np.ndarray] = {}  # motor_q, motor_v, force (B, N + 1, m) where measured
    limit = settings.divergence_limit
    limit2 = limit * limit
    dead = np.zeros(B, bool)
    for lane in lanes:
        lane.law.start_trial(index)
    commands = _commands([lane.law for lane in lanes])
    u = np.zeros((B, n))
    for i in range(N + 1):
        if vector:
            y = Measurement(x[:, :n], x[:, n:])
        else:
            y = _stacked_measurement(
                [p.measure(xb, ub) for p, xb, ub in zip(plants, xs, u, strict=True)]
            )
        Q[:, i], V[:, i] = y.q, y.v
        if NQ is not None and NV is not None:
            if quiet is None:
                y = y._replace(q=y.q + NQ[i], v=y.v + NV[i])
            else:  # a run without noise sees its state as it is (-0.0 stays -0.0)
                y = y._replace(
                    q=np.where(quiet, y.q, y.q + NQ[i]), v=np.where(quiet, y.v, y.v + NV[i])
                )
        if resolution > 0:  # an encoder's count
            y = y._replace(q=resolution * np.round(y.q / resolution))
        if readings is not None:
            readings.append(y)
            y = readings[0]
        if not vector:  # the motors and the force as the law reads them (late), as run_trial
            for name in ("motor_q", "motor_v", "force"):
                value = getattr(y, name)
                if value is not None:
                    if name not in extra:
                        extra[name] = np.empty((B, N + 1, value.shape[1]))
                    extra[name][:, i] = value
        if sensed:
            QM[:, i], VM[:, i] = y.q, y.v
        if i == N:
            break
        fb, ff = commands(i, y)
        u = fb + ff
        if clips:  # clip always; counted after the loop
            u = np.minimum(np.maximum(u, least), effort)
        FB[:, i], FF[:, i], U[:, i] = fb, ff, u
        if sent is not None:
            sent.append(u)
            u = sent[0]
        t = trajectory.t[i + 1]
        if vector:
            x = advance(x, u)
            s = np.einsum("ij,ij->i", x, x)
            if not (s < limit2).all():
                for hot in np.flatnonzero(~(s < limit2)):
                    _check(lanes, int(hot), x[hot], index, t, dead, limit)
                x[dead] = X0[dead]  # a dead run rides along on a finite state to the end
            continue
        for b, p in enumerate(plants):
            xb = p.project(steps[b](p, xs[b], u[b], dt))
            if not xb.dot(xb) < limit2:
                _check(lanes, b, xb, index, t, dead, limit)
                if dead[b]:
                    xb = x0[b]
            xs[b] = xb

    out: list[Trial | None] = []
    for b, lane in enumerate(lanes):
        if dead[b]:
            out.append(None)
            continue
        fb_all, ff_all = FB[b], FF[b]
        saturated = clipped_steps(fb_all + ff_all, effort[b]) if limited[b] else 0
        q_all, v_all = Q[b], V[b]
        trial = Trial(
            index=index,
            desired=trajectory,
            q=q_all,
            v=v_all,
            q_measured=QM[b] if sensed else q_all.copy(),
            v_measured=VM[b] if sensed else v_all.copy(),
            u=U[b],
            u_feedback=fb_all,
            u_feedforward=ff_all,
            saturated_steps=saturated,
            motor_q=extra["motor_q"][b] if "motor_q" in extra else None,
            motor_v=extra["motor_v"][b] if "motor_v" in extra else None,
            force=extra["force"][b] if "force" in extra else None,
            force_desired=lane.reference.force,
            record=lane.law.record(),
        )
        out.append(trial)
    return out


def _check(
    lanes: Sequence[Lane],
    b: int,
    x: np.ndarray,
    index: int,
    t: float,
    dead: np.ndarray,
    limit: float,
) -> None:
    """Run b's state after a step: a run that diverged gets its error and is dead."""
    if dead[b] or np.abs(x).max() < limit:
        return
    try:
        _diverged(lanes[b].plant, x, index, t)
    except DivergenceError as exc:
        lanes[b].error = exc
    dead[b] = True


def _step_of(plant: Plant, name: str, dt: float) -> Step:
    """The integrator run_trial steps ``plant`` with (its own, split into its substeps)."""
    step = integrator(name)
    if hasattr(plant, "advance"):  # a plant that steps itself (MuJoCo's own RK4)
        step = type(plant).advance
    parts = plant.substeps(dt) if hasattr(plant, "substeps") else 1
    if parts > 1:  # a spring mode too fast for one step: the held command over equal parts
        step = split(step, parts)
    return step


def _stacked_measurement(ys: Sequence[Measurement]) -> Measurement:
    """One measurement of (B, ...) arrays from B runs' measurements."""

    def stack(name: str) -> np.ndarray | None:
        parts = [getattr(y, name) for y in ys]
        return None if parts[0] is None else np.stack(parts)

    q, v = np.stack([y.q for y in ys]), np.stack([y.v for y in ys])
    return Measurement(q, v, stack("motor_q"), stack("motor_v"), stack("force"))


def _commands(laws: Sequence[Controller]) -> Callable[[int, Measurement], tuple]:
    """(i, y) -> (fb, ff), (B, n): each class of law's :meth:`Controller.batched`, in order."""
    kinds: dict[type[Controller], list[int]] = {}
    for b, law in enumerate(laws):
        kinds.setdefault(type(law), []).append(b)
    if len(kinds) == 1:
        return type(laws[0]).batched(laws).command
    parts: list[tuple[np.ndarray, BatchCommand]] = [
        (np.asarray(idx), kind.batched([laws[b] for b in idx])) for kind, idx in kinds.items()
    ]
    B = len(laws)

    def command(i: int, y: Measurement) -> tuple[np.ndarray, np.ndarray]:
        fb: np.ndarray | None = None
        ff: np.ndarray | None = None
        for idx, part in parts:
            sub = rows(y, idx)
            f, g = part.command(i, sub)
            if fb is None or ff is None:
                fb, ff = np.empty((B, f.shape[1])), np.empty((B, g.shape[1]))
            fb[idx], ff[idx] = f, g
        assert fb is not None and ff is not None
        return fb, ff

    return command


def _model_key(model: pin.Model) -> bytes:
    """The numbers that make two true models of one robot differ (inertias, armature)."""
    parts = [inertia.toDynamicParameters() for inertia in model.inertias]
    return np.concatenate([*parts, np.asarray(model.armature, float)]).tobytes()


def _stepper(
    plants: Sequence[Plant], n: int, how: str, settings: TrialSettings, dt: float
) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """(x, u) -> the (B, 2n) states one step of dt later (RK4, else semi-implicit Euler).

    'loop' runs in the compiled library where it can be had and ``settings.compiled`` is
    not 'off' (pin.aba per run in one call: the same aba, the same arithmetic, no Python
    between the runs), else in Python.
    """
    name = settings.integrator
    if how == "loop" and settings.compiled != "off":
        from replearn.runs.compiled import lockstep

        compiled = lockstep([p.robot.model for p in plants])
        if compiled is not None:
            return lambda x, u: compiled.step(x, u, dt, name)
    derivative = _dynamics(plants, n, how)
    vstep = _rk4 if name == "rk4" else _euler
    return lambda x, u: vstep(derivative, x, u, dt)


def _dynamics(plants: Sequence[Plant], n: int, how: str) -> Derivative:
    """x' = (v, ABA(q, v, u)) for the (B, 2n) states; one ABA call per true model."""
    B = len(plants)
    if how == "loop":
        pairs = [(p.robot.model, p.robot.model.createData()) for p in plants]

        def derivative(x: np.ndarray, u: np.ndarray) -> np.ndarray:
            out = np.empty_like(x)
            out[:, :n] = x[:, n:]
            for b, (model, data) in enumerate(pairs):
                out[b, n:] = pin.aba(model, data, x[b, :n], x[b, n:], u[b], CONVENTION)
            return out

        return derivative

    # Runs share a true model unless their payloads (or other differences) differ: group
    # them by the model's numbers (the robot is the same; a payload changes the last body).
    groups: dict[bytes, list[int]] = {}
    models: dict[bytes, pin.Model] = {}
    for b, p in enumerate(plants):
        model = p.robot.model
        key = _model_key(model)
        groups.setdefault(key, []).append(b)
        models.setdefault(key, model)
    parts = [
        (np.asarray(idx), pin.ModelPool(models[key], 1), len(idx) == B)
        for key, idx in groups.items()
    ]

    def parallel(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        out[:, :n] = x[:, n:]
        for idx, pool, whole in parts:
            if whole:
                out[:, n:] = pin.abaInParallel(1, pool, x[:, :n].T, x[:, n:].T, u.T).T
            else:
                xs, us = x[idx], u[idx]
                out[idx, n:] = pin.abaInParallel(1, pool, xs[:, :n].T, xs[:, n:].T, us.T).T
        return out

    return parallel


def _rk4(f: Derivative, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """replearn.plants.integrators.rk4 over the batch (the same operations in the same order)."""
    k1 = f(x, u)
    k2 = f(x + (0.5 * dt) * k1, u)
    k3 = f(x + (0.5 * dt) * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _euler(f: Derivative, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """replearn.plants.integrators.semi_implicit_euler over the batch."""
    n = x.shape[1] // 2
    a = f(x, u)[:, n:]
    out = np.empty_like(x)
    out[:, n:] = x[:, n:] + dt * a
    out[:, :n] = x[:, :n] + dt * out[:, n:]
    return out
