"""The trial model: how a change of the feedforward changes a whole trial's error, to first order.

Readings, our choices and what was measured: ``docs/readings.md``
(replearn.analysis.trial_model).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# the per-sample Jacobians, here before replearn.analysis.jacobians held them
from replearn.analysis.jacobians import FD_TOLERANCE as FD_TOLERANCE
from replearn.analysis.jacobians import continuous_jacobian as continuous_jacobian
from replearn.analysis.jacobians import fd_step_jacobian as fd_step_jacobian
from replearn.analysis.jacobians import midpoint_step_jacobians, step_jacobians
from replearn.analysis.jacobians import step_jacobian as step_jacobian
from replearn.core.task import Task
from replearn.core.trial import Trial
from replearn.errors import ReplearnError
from replearn.model.gains import default_pd, per_joint, spring_damping
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory
from replearn.options import Gain
from replearn.plants.base import Measurement, Plant
from replearn.plants.flexible import FlexibleJoints, FlexiblePlant
from replearn.plants.integrators import integrator
from replearn.plants.rigid import RigidPlant


def model_plant(model: Robot, joints: object | None = None) -> Plant:
    """The law's nominal model wrapped like the plant it drives.

    A flexible-joint plant when ``joints`` (the task's plant spec) is a
    :class:`~replearn.plants.flexible.FlexibleJoints`, else the rigid robot.
    """
    if isinstance(joints, FlexibleJoints):
        damping = 0.0 if joints.damping is None else joints.damping
        return FlexiblePlant(model, joints.stiffness, joints.motor_inertia, damping)
    return RigidPlant(model)


@dataclass
class TrialModel:
    """The linearised closed-loop trial: G (feedforward change -> link position error change).

    Attributes:
        A: closed-loop transitions A_i - B_i K, (N, ns, ns).
        B: input matrices B_i, (N, ns, dof).
        K: the PD as a state feedback, fb = -K x (dof, ns): kp on the link positions, kd on
            the link velocities.
        dt: sample time, s.
    """

    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    dt: float

    @property
    def steps(self) -> int:
        """N, the number of commands."""
        return self.B.shape[0]

    @property
    def dof(self) -> int:
        """Number of commands per sample."""
        return self.B.shape[2]

    @property
    def states(self) -> int:
        """Ns, the length of the state."""
        return self.A.shape[1]

    # -- the forward map --------------------------------------------------------------------
    def state_response(self, du: np.ndarray) -> np.ndarray:
        """Dx at samples 0..N (dx_0 = 0) for a feedforward change du (N, dof): (N + 1, ns)."""
        du = np.asarray(du, float).reshape(self.steps, self.dof)
        A = self.A
        b = (self.B @ du[..., None])[..., 0]  # B_i du_i, all at once
        dx = np.zeros((self.steps + 1, self.states))
        x = dx[0]
        for i in range(self.steps):
            x = dx[i + 1] = A[i].dot(x) + b[i]
        return dx

    def apply(self, du: np.ndarray) -> np.ndarray:
        """G du: the change of the link position error at samples 1..N, (N, dof)."""
        return self.state_response(du)[1:, : self.dof]

    def adjoint(self, w: np.ndarray) -> np.ndarray:
        """G^T w for w (N, dof) on samples 1..N: the change of feedforward direction, (N, dof)."""
        wx = np.zeros((self.steps + 1, self.states))
        wx[1:, : self.dof] = np.asarray(w, float).reshape(self.steps, self.dof)  # C^T w
        return self.state_adjoint(wx)

    def state_adjoint(self, wx: np.ndarray) -> np.ndarray:
        """The gradient over du of sum_i wx_i . dx_i, for weights wx (N + 1, ns) on the states.

        The adjoint of :meth:`state_response`; :meth:`adjoint` is its case with weights on
        the link positions only.
        """
        wx = np.asarray(wx, float).reshape(self.steps + 1, self.states)
        A = self.A
        lams = np.empty((self.steps, self.states))  # lambda_{i+1}, the costate after sample i
        lam = wx[-1].copy()
        for i in range(self.steps - 1, -1, -1):
            lams[i] = lam
            lam = A[i].T.dot(lam) + wx[i]
        return (self.B.transpose(0, 2, 1) @ lams[..., None])[..., 0]

    def feedback_change(self, du: np.ndarray) -> np.ndarray:
        """The change of the PD feedback at samples 0..N-1 that du causes, -K dx_i, (N, dof)."""
        return -self.state_response(du)[:-1] @ self.K.T

    def feedback_adjoint(self, w: np.ndarray) -> np.ndarray:
        """The adjoint of :meth:`feedback_change`, (N, dof) -> (N, dof)."""
        wx = np.zeros((self.steps + 1, self.states))
        wx[:-1] = -np.asarray(w, float).reshape(self.steps, self.dof) @ self.K
        return self.state_adjoint(wx)

    def velocity_change(self, du: np.ndarray) -> np.ndarray:
        """The change of the link velocity at samples 0..N that du causes, (N + 1, dof)."""
        half = self.states // 2
        return self.state_response(du)[:, half : half + self.dof]

    # -- sizes ------------------------------------------------------------------------------
    def norm(self, iterations: int = 30, seed: int = 0) -> float:
        """||G||_2 (largest singular value) by power iteration on G^T G."""
        return power_norm(self.apply, self.adjoint, (self.steps, self.dof), iterations, seed)


def power_norm(
    apply: Callable[[np.ndarray], np.ndarray],
    adjoint: Callable[[np.ndarray], np.ndarray],
    shape: tuple[int, ...],
    iterations: int = 30,
    seed: int = 0,
) -> float:
    """Largest singular value of a linear map from its application and its adjoint."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(shape)
    x /= np.linalg.norm(x)
    sigma = 0.0
    for _ in range(iterations):
        y = adjoint(apply(x))
        s = np.linalg.norm(y)
        if s == 0:
            return 0.0
        new = float(np.sqrt(s))
        x = y / s
        if abs(new - sigma) <= 1e-6 * new:
            return new
        sigma = new
    return sigma


def feedback_matrix(
    kp: np.ndarray, kd: np.ndarray, states: int, kv: np.ndarray | None = None
) -> np.ndarray:
    """K with fb = -K x: kp on the link positions (x[:dof]), kd on the link velocities.

    ``kv`` (flexible joints, states (q, theta, q', theta')): the spring damping
    kv (q' - theta') added to the feedback, i.e. -kv on q' and +kv on theta' in -K.
    """
    n = kp.size
    half = states // 2
    K = np.zeros((n, states))
    K[:, :n] = np.diag(kp)
    K[:, half : half + n] = np.diag(kd)
    if kv is not None:
        K[:, half : half + n] -= np.diag(kv)
        K[:, half + n : half + 2 * n] = np.diag(kv)
    return K


@dataclass
class Loop:
    """A law's current-trial feedback as a state feedback around a reference.

    fb_i = -K (x_i - x_ref,i), with x read from the measurement (link q, q'; motor angles and
    rates too on flexible joints). On a rigid robot that is the PD -kp e - kd e'; on flexible
    joints the PD on the links plus the spring damping kv ((q' - theta') - (q_d' -
    theta_d')), the damping :func:`replearn.model.gains.spring_damping`
    chooses (an undamped spring under a link PD rings and diverges).

    Attributes:
        plant: the law's model plant (:func:`model_plant`).
        K: (dof, ns).
        x_ref: the desired state along the motion, (N + 1, ns).
        u_ref: the model's command along it (its inverse dynamics), (N, dof).
        kp, kd: the PD gains; kv the spring damping or None.
    """

    plant: Plant
    K: np.ndarray
    x_ref: np.ndarray
    u_ref: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    kv: np.ndarray | None = None

    def state(self, y: Measurement) -> np.ndarray:
        """The state as the model plant lays it out, from a measurement."""
        if isinstance(self.plant, FlexiblePlant):
            return np.concatenate([y.q, y.motor_q, y.v, y.motor_v])
        return np.concatenate([y.q, y.v])

    def states(self, y: Measurement) -> np.ndarray:
        """:meth:`state` of a batch's measurement ((B, dof) arrays), (B, ns)."""
        if isinstance(self.plant, FlexiblePlant):
            return np.concatenate([y.q, y.motor_q, y.v, y.motor_v], axis=1)
        return np.concatenate([y.q, y.v], axis=1)

    @property
    def is_pd(self) -> bool:
        """Whether fb = -K dx is the PD on the links alone (a rigid robot)."""
        return self.kv is None and self.K.shape[1] == 2 * self.kp.size

    def feedback(self, i: int, y: Measurement) -> np.ndarray:
        """Fb_i = -K (x_i - x_ref,i); on a rigid robot as the PD -kp e - kd e' (2.16).

        The PD's elementwise form is the same quantity as the product by K (whose other
        entries are zero) in the arithmetic a pd law and the compiled trial use.
        """
        if self.is_pd:
            n, x = self.kp.size, self.x_ref[i]
            return -self.kp * (y.q - x[:n]) - self.kd * (y.v - x[n:])
        return -self.K @ (self.state(y) - self.x_ref[i])


def closed_loop(
    task: Task,
    kp: Gain | None = None,
    kd: Gain | None = None,
    bandwidth: float = 10.0,
) -> Loop:
    """The model plant, its desired reference and the law's feedback for ``task``.

    Default PD gains: bandwidth^2 and 2 bandwidth times the inertia each joint sees at the
    start, diag M~(q_d(0)) -- plus the motor inertia J on flexible joints, the inertia the
    motor moves at low frequency.
    """
    plant = model_plant(task.model, task.plant)
    n = task.model.dof
    x_ref, u_ref = desired_reference(plant, task.trajectory)
    dkp, dkd = default_pd(task.model, task.trajectory.q[0], bandwidth)
    kv = None
    if isinstance(plant, FlexiblePlant):
        scale = 1.0 + plant.motor_inertia / np.diag(task.model.mass_matrix(task.trajectory.q[0]))
        dkp, dkd = dkp * scale, dkd * scale
        kv = spring_damping(plant.stiffness, plant.motor_inertia, task.dt)
    kp_ = dkp if kp is None else per_joint(kp, n, "kp")
    kd_ = dkd if kd is None else per_joint(kd, n, "kd")
    K = feedback_matrix(kp_, kd_, x_ref.shape[1], kv)
    return Loop(plant, K, x_ref, u_ref, kp_, kd_, kv)


def linearise(
    plant: Plant,
    states: np.ndarray,
    commands: np.ndarray,
    K: np.ndarray,
    dt: float,
    method: str = "rk4",
    midpoint: bool = False,
) -> TrialModel:
    """The trial model around the reference (states (N + 1, ns), commands (N, dof)).

    K: the law's state feedback, fb = -K dx (:func:`feedback_matrix`). ``midpoint``: on a
    rigid robot (:class:`RigidPlant` itself) with RK4, the Jacobians taken once per step
    (:func:`~replearn.analysis.jacobians.midpoint_step_jacobians`), a quarter of the
    Pinocchio calls; elsewhere it changes nothing.
    """
    N = commands.shape[0]
    if midpoint and method == "rk4" and type(plant) is RigidPlant:
        A, B = midpoint_step_jacobians(plant, states[: N + 1], commands, dt)
    else:
        A, B = step_jacobians(plant, states[:N], commands, dt, method)
    A -= B @ K
    return TrialModel(A, B, K, dt)


#: a trial model is kept for a new trajectory where its Jacobians there are within this
#: fraction of the new ones (:func:`reusable`).
REUSE_TOLERANCE = 1e-3
#: how many samples :func:`reusable` judges by: spread over the trial, and where it moved most.
REUSE_SAMPLES = 16


def reusable(
    G: TrialModel,
    plant: Plant,
    states: np.ndarray,
    commands: np.ndarray,
    old_states: np.ndarray,
    old_commands: np.ndarray,
    tolerance: float | None = None,
) -> bool:
    """Whether G, linearised along (old_states, old_commands), is ``plant``'s along the new ones.

    The Jacobians of ``plant`` (states (N + 1, ns), commands (N, dof)) are computed at
    :data:`REUSE_SAMPLES` samples spread over the trial and as many where the states and
    commands moved most, and compared with G's there: the largest change of A - I and of B,
    relative to their largest entry, within ``tolerance`` (None: :data:`REUSE_TOLERANCE`).
    """
    tolerance = REUSE_TOLERANCE if tolerance is None else tolerance
    N = G.steps
    if states.shape != old_states.shape or commands.shape != (N, G.dof):
        return False
    moved = np.abs(states[:N] - old_states[:N]).max(axis=1)
    moved += np.abs(commands - old_commands).max(axis=1)
    rows = np.unique(np.concatenate([
        np.linspace(0, N - 1, REUSE_SAMPLES).astype(int),
        np.argsort(moved)[-REUSE_SAMPLES:],
    ]))  # fmt: skip
    A, B = step_jacobians(plant, states[rows], commands[rows], G.dt)
    A -= B @ G.K
    eye = np.eye(G.states)
    change_A = np.abs(A - G.A[rows]).max() / max(np.abs(G.A[rows] - eye).max(), 1e-300)
    change_B = np.abs(B - G.B[rows]).max() / max(np.abs(G.B[rows]).max(), 1e-300)
    return max(change_A, change_B) <= tolerance


def trial_states(plant: Plant, trial: Trial) -> np.ndarray:
    """The state along a finished trial as ``plant`` lays it out, (N + 1, ns).

    Rigid: (q, q'); flexible: (q, theta, q', theta') from the motor measurements.
    """
    if isinstance(plant, FlexiblePlant):
        if trial.motor_q is None or trial.motor_v is None:
            raise ReplearnError("a flexible trial model needs the trial's motor positions.")
        return np.hstack([trial.q, trial.motor_q, trial.v, trial.motor_v])
    if isinstance(plant, RigidPlant):
        return np.hstack([trial.q, trial.v])
    raise ReplearnError(
        f"cannot read the state of a {type(plant).__name__} from a trial; linearise along a "
        "simulation of the model instead (simulate_reference)."
    )


def simulate_reference(
    plant: Plant,
    trajectory: Trajectory,
    feedforward: np.ndarray,
    K: np.ndarray | None = None,
    x_ref: np.ndarray | None = None,
    method: str = "rk4",
) -> tuple[np.ndarray, np.ndarray]:
    """The model's own trial under feedforward - K (x - x_ref): (states (N + 1, ns), commands).

    K None: open loop.
    """
    step = integrator(method)
    tr = trajectory
    x = plant.initial_state(tr.q[0], tr.v[0].copy(), tr.a[0].copy())
    N, n = tr.steps, plant.dof
    X = np.empty((N + 1, x.size))
    U = np.empty((N, n))
    X[0] = x
    for i in range(N):
        U[i] = feedforward[i]
        if K is not None and x_ref is not None:
            U[i] = U[i] - K @ (x - x_ref[i])
        x = plant.project(step(plant, x, U[i], tr.dt))
        X[i + 1] = x
    return X, U


def desired_reference(plant: Plant, trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """States and commands on the desired motion by the model's inverse dynamics.

    Rigid: x = (q_d, q_d'), u = ID(q_d, q_d', q_d''). Flexible: the motor angles that give
    the link's torque, theta = q_d + K^-1 tau, their rate by differences of the samples, and
    u = J theta'' + D theta' + tau. Other plants: :func:`simulate_reference` under the rigid
    inverse dynamics with the PD gains zero (open loop).
    """
    tr, robot = trajectory, plant.robot
    N = tr.steps
    tau = np.stack([robot.inverse_dynamics(tr.q[i], tr.v[i], tr.a[i]) for i in range(N + 1)])
    if isinstance(plant, RigidPlant):
        return np.hstack([tr.q, tr.v]), tau[:-1].copy()
    if isinstance(plant, FlexiblePlant):
        theta = tr.q + tau / plant.stiffness
        theta_v = np.gradient(theta, tr.dt, axis=0)
        theta_a = np.gradient(theta_v, tr.dt, axis=0)
        u = plant.motor_inertia * theta_a + plant.motor_damping * theta_v + tau
        return np.hstack([tr.q, theta, tr.v, theta_v]), u[:-1].copy()
    return simulate_reference(plant, tr, tau[:-1])


def trial_model(loop: Loop, trajectory: Trajectory, along: Trial | None = None) -> TrialModel:
    """G of the law's model plant closed with its feedback, along a trial or q_d.

    ``along``: linearise along that finished trial's states and applied commands (the
    saturated ones: what the robot got); None: along the desired motion with the model's
    inverse dynamics (``loop.x_ref``, ``loop.u_ref``). The integrator is RK4, run_trial's
    default.
    """
    if along is None:
        X, U = loop.x_ref, loop.u_ref
    else:
        X, U = trial_states(loop.plant, along), along.u
    return linearise(loop.plant, X, U, loop.K, trajectory.dt)
