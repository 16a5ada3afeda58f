"""Runs of the same robot that differ only in numbers, simulated in lockstep as one batch.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.runs.batch).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.controllers.base import Controller, TableCommand, Task
from replearn.core.trial import Trial
from replearn.errors import ReplearnError
from replearn.model.loading import load_robot
from replearn.model.robot import Robot
from replearn.runs.config import RunConfig
from replearn.runs.history import History, Resolved, RunStatus, keep_of
from replearn.runs.simulate import DivergenceError, TrialSettings, _diverged, clipped_steps
from replearn.runs.supervisor import Supervisor

#: the laws whose command is vectorised here: PD feedback plus a per-sample feedforward.
BATCH_LAWS = ("pd", "pd-feedforward")
#: Python prefix of a motion given as a Trajectory object (api.PYTHON_MOTION).
_PYTHON_MOTION = "python:"
#: the fields that must be equal within a batch (with the robot's plant and law checks).
KEY_FIELDS = (
    "robot",
    "lock",
    "lock_gripper",
    "trajectory",
    "motion",
    "duration",
    "dt",
    "trials",
    "integrator",
    "saturate",
    "initial_error",
    "max_samples",
)


def refusal(config: RunConfig) -> str | None:
    """Why ``config`` cannot run in a batch (one line), or None if it can."""
    if config.controller not in BATCH_LAWS:
        return f"the law '{config.controller}' is not batched (only {', '.join(BATCH_LAWS)})"
    if config.plant.kind != "rigid":
        return f"the plant is {config.plant.kind}; only the rigid plant is batched"
    if config.simulator != "pinocchio":
        return f"the simulator is {config.simulator}; only Pinocchio's is batched"
    if config.friction:
        return "the friction plant is not batched"
    timing = config.measure_delay or config.command_delay or config.encoder_resolution
    if config.joint_friction is not None or config.armature is not None or timing:
        return "joint friction, armature, delays and encoder rounding are not batched"
    if config.payload_variation:
        return "payload_variation changes each run's true model per trial; not batched"
    if config.memory is not None:
        return "a run loading a memory is not batched"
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
    """(groups of indexes that batch together, indexes that must run alone)."""
    groups: dict[Hashable, list[int]] = {}
    alone = []
    for i, c in enumerate(configs):
        key = batch_key(c)
        if key is None:
            alone.append(i)
        else:
            groups.setdefault(key, []).append(i)
    return list(groups.values()), alone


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
        from replearn.plants.rigid import RigidPlant
        from replearn.runs.api import build

        self.config = config
        built = build(config, robot=robot)
        self.built = built
        plant = built.plant
        if type(plant) is not RigidPlant:
            raise ReplearnError(f"batch: the plant is {type(plant).__name__}, not rigid")
        if plant.robot.model.nq != plant.dof:
            raise ReplearnError("batch: a robot with (cos, sin) joints is not batched")
        self.plant = plant
        law: Controller = adapt(built.law, plant)
        self.law = law
        trajectory = built.reference.trajectory
        trajectory.check_fits(plant.robot)
        self.rng = np.random.default_rng(config.seed)
        law.reset(Task(built.reference, built.nominal, plant.spec))
        self.history = History(
            Resolved.of(plant, law.name, built.reference, built.nominal),
            keep=keep_of(config.keep),
            true_robot=plant.robot,
        )
        self.error: BaseException | None = None
        self.done = False
        # as execute's: acting where the config supervises, else only watching
        self.supervisor = Supervisor(act=config.supervise, noise=config.noise)
        self.supervisor.start(law, trajectory.steps, self.history.annotations)

    def command(self) -> TableCommand:
        """The law's PD gains and feedforward table for the trial just started (its declaration)."""
        command = self.law.table_command()
        if command is None or command.model is not None or command.feedforward_limit is not None:
            raise ReplearnError(f"batch: the law {self.law.name} is not batched")
        return command

    def finish(self) -> Outcome:
        from replearn.runs.api import describe

        describe(self.history, self.config, self.built)
        return Outcome(self.history, self.error)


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
    """learn() for every run at once: a batched trial, then each law's own update."""
    settings = TrialSettings(
        integrator=config.integrator,
        saturate=config.saturate,
        noise=None,
        initial_error=config.initial_error,
    )
    trials = config.trials
    for k in range(1, trials + 1):
        active = [r for r in runs if not r.done]
        if not active:
            break
        results = _batched_trial(active, k, settings, dynamics)
        for run, trial in zip(active, results, strict=True):
            if trial is None and run.supervisor.diverged(run.error, k):  # type: ignore[arg-type]
                run.error = None  # learning stopped; the trials go on with the best memory
                if k == trials:
                    run.history.end(RunStatus.COMPLETE)
                    run.done = True
                continue
            if trial is None:  # diverged: the error is the run's
                assert isinstance(run.error, DivergenceError)
                run.history.end(RunStatus.DIVERGED, str(run.error))
                run.error.history = run.history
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
                run.law.learn(trial)
                run.supervisor.learnt(trial)


def _batched_trial(
    runs: list[_Run], index: int, settings: TrialSettings, dynamics: str
) -> list[Trial | None]:
    """run_trial for every run in lockstep; None for a run that diverged (run.error set)."""
    from replearn.runs.simulate import MeasurementNoise

    first = runs[0]
    trajectory = first.built.reference.trajectory
    B, n, N, dt = len(runs), first.plant.dof, trajectory.steps, trajectory.dt
    q0 = trajectory.q[0] + np.asarray(settings.initial_error, float)
    x0 = np.stack([r.plant.initial_state(q0, trajectory.v[0].copy()) for r in runs])
    x = x0.copy()
    for r in runs:
        r.law.start_trial(index)
    commands = [r.command() for r in runs]
    kp = np.stack([c.kp for c in commands])
    kd = np.stack([c.kd for c in commands])
    H = np.ascontiguousarray(np.stack([c.table for c in commands], axis=1))  # (N, B, n)
    limits = [r.plant.robot.limits for r in runs]
    saturate = settings.saturate and all(lim.has_effort for lim in limits)
    effort = np.stack([lim.effort for lim in limits]) if saturate else None
    least = None if effort is None else -effort
    qd, vd = trajectory.q, trajectory.v

    # Noise: each run's generator draws (q, v) per sample as run_trial does; drawn for the
    # whole trial at once, which is the same stream (Generator.standard_normal keeps no
    # state between calls).
    noisy = [r.config.noise for r in runs]
    NQ: np.ndarray | None = None
    NV: np.ndarray | None = None
    if any(noisy):
        noise = MeasurementNoise()
        sigma_q = noise.position * np.sqrt(np.mean(trajectory.q**2, axis=0))
        sigma_v = noise.velocity * np.sqrt(np.mean(trajectory.v**2, axis=0))
        NQ, NV = np.zeros((N + 1, B, n)), np.zeros((N + 1, B, n))
        for b, r in enumerate(runs):
            if noisy[b]:
                z = r.rng.standard_normal((N + 1, 2, n))
                NQ[:, b] = sigma_q * z[:, 0]
                NV[:, b] = sigma_v * z[:, 1]

    derivative = _dynamics([r.plant for r in runs], n, dynamics)
    step = _rk4 if settings.integrator == "rk4" else _euler

    # Run-major (B, N + 1, n): each run's series is a contiguous block, handed to its Trial
    # as a view (no copy); the commands likewise (B, N, n).
    Q, V = np.empty((B, N + 1, n)), np.empty((B, N + 1, n))
    QM, VM = (np.empty((B, N + 1, n)), np.empty((B, N + 1, n))) if NQ is not None else (Q, V)
    U, FB, FF = np.empty((B, N, n)), np.empty((B, N, n)), np.empty((B, N, n))
    limit = settings.divergence_limit
    limit2 = limit * limit
    dead = np.zeros(B, bool)
    for i in range(N + 1):
        q, v = x[:, :n], x[:, n:]
        Q[:, i], V[:, i] = q, v
        if NQ is not None and NV is not None:
            q = q + NQ[i]
            v = v + NV[i]
            QM[:, i], VM[:, i] = q, v
        if i == N:
            break
        fb = -kp * (q - qd[i]) - kd * (v - vd[i])
        ff = H[i]
        u = fb + ff
        if effort is not None and least is not None:
            u = np.minimum(np.maximum(u, least), effort)
        FB[:, i], FF[:, i], U[:, i] = fb, ff, u
        x = step(derivative, x, u, dt)
        s = np.einsum("ij,ij->i", x, x)
        if not (s < limit2).all():
            for hot in np.flatnonzero(~(s < limit2)):
                b = int(hot)
                if dead[b] or np.abs(x[b]).max() < limit:
                    continue
                try:
                    _diverged(runs[b].plant, x[b], index, trajectory.t[i + 1])
                except DivergenceError as exc:
                    runs[b].error = exc
                dead[b] = True
            x[dead] = x0[dead]  # a dead run rides along on a finite state until the trial ends

    out: list[Trial | None] = []
    for b, r in enumerate(runs):
        if dead[b]:
            out.append(None)
            continue
        fb_all, ff_all = FB[b], FF[b]
        saturated = 0 if effort is None else clipped_steps(fb_all + ff_all, effort[b])
        q_all, v_all = Q[b], V[b]
        trial = Trial(
            index=index,
            desired=trajectory,
            q=q_all,
            v=v_all,
            q_measured=QM[b] if noisy[b] else q_all.copy(),
            v_measured=VM[b] if noisy[b] else v_all.copy(),
            u=U[b],
            u_feedback=fb_all,
            u_feedforward=ff_all,
            saturated_steps=saturated,
            record=r.law.record(),
        )
        out.append(trial)
    return out


def _dynamics(plants: list, n: int, how: str):
    """x' = (v, ABA(q, v, u)) for the (B, 2n) states; one ABA call per true model."""
    B = len(plants)
    if how == "loop":
        pairs = [(p.robot.model, p.robot.model.createData()) for p in plants]

        def derivative(x: np.ndarray, u: np.ndarray) -> np.ndarray:
            out = np.empty_like(x)
            out[:, :n] = x[:, n:]
            for b, (model, data) in enumerate(pairs):
                out[b, n:] = pin.aba(model, data, x[b, :n], x[b, n:], u[b])
            return out

        return derivative

    # Runs share a true model unless their payloads differ: group them by the model object's
    # numbers (the robot is the same; the payload changes the last body's inertia).
    groups: dict[bytes, list[int]] = {}
    models: dict[bytes, pin.Model] = {}
    for b, p in enumerate(plants):
        model = p.robot.model
        key = np.concatenate([inertia.toDynamicParameters() for inertia in model.inertias])
        groups.setdefault(key.tobytes(), []).append(b)
        models.setdefault(key.tobytes(), model)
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


def _rk4(f, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """replearn.plants.integrators.rk4 over the batch (the same operations in the same order)."""
    k1 = f(x, u)
    k2 = f(x + (0.5 * dt) * k1, u)
    k3 = f(x + (0.5 * dt) * k2, u)
    k4 = f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def _euler(f, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """replearn.plants.integrators.semi_implicit_euler over the batch."""
    n = x.shape[1] // 2
    a = f(x, u)[:, n:]
    out = np.empty_like(x)
    out[:, n:] = x[:, n:] + dt * a
    out[:, :n] = x[:, :n] + dt * out[:, n:]
    return out
