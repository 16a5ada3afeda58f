"""The Jacobians of one integrator step of a model plant: per sample, and for a whole trial.

:func:`step_jacobians` linearises every sample of a trial at once: the Pinocchio calls
(``computeABADerivatives``, which also gives the acceleration) run stage by stage over all
samples, and the chain rule through the RK4 stages is a batched matrix product. Readings:
``docs/readings.md`` (replearn.controllers.norm_optimal, "Cost of the update").
"""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.model.robot import Robot
from replearn.plants.base import Plant
from replearn.plants.flexible import FlexiblePlant
from replearn.plants.friction import FrictionPlant
from replearn.plants.integrators import integrator
from replearn.plants.rigid import RigidPlant

#: relative disagreement of the two finite-difference steps above which we warn.
FD_TOLERANCE = 1e-4


def continuous_jacobian(plant: Plant, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    """D f/dx (ns, ns) and df/du (ns, dof) of x' = f(x, u), analytically.

    Rigid, flexible, and rigid with joint friction (:class:`FrictionPlant`).
    """
    robot = plant.robot
    n = robot.dof
    if isinstance(plant, FlexiblePlant):
        K, Jm, D = plant.stiffness, plant.motor_inertia, plant.motor_damping
        q, theta, v = x[:n], x[n : 2 * n], x[2 * n : 3 * n]
        tau = K * (theta - q)
        dq, dv, Minv = pin.computeABADerivatives(
            robot.model, robot.data, robot.configuration(q), v, tau
        )
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        Fx = np.zeros((4 * n, 4 * n))
        Fx[: 2 * n, 2 * n :] = np.eye(2 * n)
        Fx[2 * n : 3 * n, :n] = dq - Minv * K[None, :]
        Fx[2 * n : 3 * n, n : 2 * n] = Minv * K[None, :]
        Fx[2 * n : 3 * n, 2 * n : 3 * n] = dv
        Fx[3 * n :, :n] = np.diag(K / Jm)
        Fx[3 * n :, n : 2 * n] = -np.diag(K / Jm)
        Fx[3 * n :, 3 * n :] = -np.diag(D / Jm)
        Fu = np.zeros((4 * n, n))
        Fu[3 * n :] = np.diag(1.0 / Jm)
        return Fx, Fu
    if isinstance(plant, RigidPlant):
        q, v = x[:n], x[n:]
        tau, dloss = u, None
        if isinstance(plant, FrictionPlant):  # tau = u - D q' - F_c tanh(q' / v_s)
            vs = plant.stiction_speed
            slope = np.tanh(v / vs)
            tau = u - plant.damping * v - plant.friction * slope
            dloss = plant.damping + plant.friction * (1.0 - slope**2) / vs
        dq, dv, Minv = pin.computeABADerivatives(
            robot.model, robot.data, robot.configuration(q), v, tau
        )
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        Fx = np.zeros((2 * n, 2 * n))
        Fx[:n, n:] = np.eye(n)
        Fx[n:, :n] = dq
        Fx[n:, n:] = dv if dloss is None else dv - Minv * dloss[None, :]
        Fu = np.zeros((2 * n, n))
        Fu[n:] = Minv
        return Fx, Fu
    raise ReplearnError(f"no analytical derivative for a {type(plant).__name__}")


def _analytic(plant: Plant) -> bool:
    return type(plant) in (RigidPlant, FlexiblePlant, FrictionPlant)


def step_jacobian(
    plant: Plant, x: np.ndarray, u: np.ndarray, dt: float, method: str = "rk4"
) -> tuple[np.ndarray, np.ndarray]:
    """A = dF/dx and B = dF/du of one integrator step F(x, u) with u held.

    Rigid and flexible plants: the chain rule through the stages with the analytical
    :func:`continuous_jacobian`. Other plants: :func:`fd_step_jacobian`.
    """
    if not _analytic(plant):
        return fd_step_jacobian(plant, x, u, dt, method)
    ns, n = x.size, u.size
    eye = np.eye(ns)
    f = plant.derivative
    if method == "euler":
        half = ns // 2
        Fx, Fu = continuous_jacobian(plant, x, u)
        # v+ = v + dt a(x, u); p+ = p + dt v+
        A, B = np.zeros((ns, ns)), np.zeros((ns, n))
        A[half:] = eye[half:] + dt * Fx[half:]
        B[half:] = dt * Fu[half:]
        A[:half] = eye[:half] + dt * A[half:]
        B[:half] = dt * B[half:]
        return A, B
    if method != "rk4":
        raise ReplearnError(f"no trial model for the integrator '{method}' (rk4 or euler).")
    # the four RK4 stages' states, then the chain rule through them (:func:`_chain`)
    x2 = x + 0.5 * dt * f(x, u)
    x3 = x + 0.5 * dt * f(x2, u)
    x4 = x + dt * f(x3, u)
    stages = []
    for s in (x, x2, x3, x4):
        F, U = continuous_jacobian(plant, s, u)
        stages.append((s, F, U))
    return _chain(dt, stages)


def fd_step_jacobian(
    plant: Plant,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    method: str = "rk4",
    rel_step: float = 1e-6,
    check: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Central finite differences of ``plant.project(step(x, u))``, checked.

    Each column is differenced with step ``rel_step * max(1, |z|)`` and, when ``check``, once
    more with twice that step; where the two disagree by more than :data:`FD_TOLERANCE`
    relative to the column's size (a contact switching inside the step, say) a
    ReplearnWarning says so.
    """
    step = integrator(method)

    def F(xx: np.ndarray, uu: np.ndarray) -> np.ndarray:
        return plant.project(step(plant, xx, uu, dt))

    z = np.concatenate([x, u])
    ns = x.size

    def column(j: int, h: float) -> np.ndarray:
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        return (F(zp[:ns], zp[ns:]) - F(zm[:ns], zm[ns:])) / (2 * h)

    J = np.empty((ns, z.size))
    worst = 0.0
    for j in range(z.size):
        h = rel_step * max(1.0, abs(z[j]))
        J[:, j] = column(j, h)
        if check:
            other = column(j, 2 * h)
            scale = max(np.abs(J[:, j]).max(), 1e-12)
            worst = max(worst, float(np.abs(other - J[:, j]).max() / scale))
    if check and worst > FD_TOLERANCE:
        warnings.warn(
            f"trial model of {type(plant).__name__}: finite differences of one step disagree "
            f"by {worst:.1e} between two step sizes (a non-smooth term in the step?); the "
            "linear trial model is rough there.",
            ReplearnWarning,
            stacklevel=3,
        )
    return J[:, :ns], J[:, ns:]




def _aba_derivatives(
    robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """q'', dq''/dq, dq''/dq' and M^-1 at each row of (q, v, tau): (S, n) and (S, n, n) x 3."""
    model, data = robot.model, robot.data
    S, n = v.shape
    cfg = np.ascontiguousarray(robot.configurations(q))
    v, tau = np.ascontiguousarray(v), np.ascontiguousarray(tau)
    a = np.empty((S, n))
    dq, dv, Minv = np.empty((S, n, n)), np.empty((S, n, n)), np.empty((S, n, n))
    derivatives = pin.computeABADerivatives
    for i in range(S):
        dq[i], dv[i], Minv[i] = derivatives(model, data, cfg[i], v[i], tau[i])
        a[i] = data.ddq
    lower = np.tril_indices(n, -1)  # Pinocchio fills the upper triangle of M^-1
    Minv[:, lower[0], lower[1]] = Minv[:, lower[1], lower[0]]
    return a, dq, dv, Minv


def _torque(plant: Plant, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q, v, the torque on the links) at each row for ABA; the plant's rows (S, ns), (S, dof)."""
    n = plant.robot.dof
    if isinstance(plant, FlexiblePlant):
        q = x[:, :n]
        return q, x[:, 2 * n : 3 * n], plant.stiffness * (x[:, n : 2 * n] - q)
    q, v = x[:, :n], x[:, n:]
    if isinstance(plant, FrictionPlant):  # tau = u - D q' - F_c tanh(q' / v_s)
        loss = plant.damping * v + plant.friction * np.tanh(v / plant.stiction_speed)
        return q, v, u - loss
    return q, v, u


def _assemble(
    plant: Plant,
    x: np.ndarray,
    u: np.ndarray,
    derivatives: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F(x, u), dF/dx and dF/du from ABA's (q'', dq''/dq, dq''/dq', M^-1) at the rows."""
    robot = plant.robot
    n, S = robot.dof, x.shape[0]
    eye = np.eye(n)
    a, dq, dv, Minv = derivatives
    if isinstance(plant, FlexiblePlant):
        K, Jm, D = plant.stiffness, plant.motor_inertia, plant.motor_damping
        q, theta, w = x[:, :n], x[:, n : 2 * n], x[:, 3 * n :]
        spring = K * (theta - q)
        f = np.hstack([x[:, 2 * n :], a, (u - spring - D * w) / Jm])
        Fx = np.zeros((S, 4 * n, 4 * n))
        Fx[:, : 2 * n, 2 * n :] = np.eye(2 * n)
        Fx[:, 2 * n : 3 * n, :n] = dq - Minv * K[None, None, :]
        Fx[:, 2 * n : 3 * n, n : 2 * n] = Minv * K[None, None, :]
        Fx[:, 2 * n : 3 * n, 2 * n : 3 * n] = dv
        Fx[:, 3 * n :, :n] = np.diag(K / Jm)
        Fx[:, 3 * n :, n : 2 * n] = -np.diag(K / Jm)
        Fx[:, 3 * n :, 3 * n :] = -np.diag(D / Jm)
        Fu = np.zeros((S, 4 * n, n))
        Fu[:, 3 * n :] = eye / Jm
        return f, Fx, Fu
    if not isinstance(plant, RigidPlant):
        raise ReplearnError(f"no analytical derivative for a {type(plant).__name__}")
    v = x[:, n:]
    f = np.hstack([v, a])
    Fx = np.zeros((S, 2 * n, 2 * n))
    Fx[:, :n, n:] = eye
    Fx[:, n:, :n] = dq
    Fx[:, n:, n:] = dv
    if isinstance(plant, FrictionPlant):  # d/dq' of -D q' - F_c tanh(q' / v_s)
        vs = plant.stiction_speed
        dloss = plant.damping + plant.friction * (1.0 - np.tanh(v / vs) ** 2) / vs
        Fx[:, n:, n:] -= Minv * dloss[:, None, :]
    Fu = np.zeros((S, 2 * n, n))
    Fu[:, n:] = Minv
    return f, Fx, Fu


def continuous_jacobians(
    plant: Plant, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F(x, u), dF/dx and dF/du of x' = F(x, u) at each row of x (S, ns) and u (S, dof).

    :func:`continuous_jacobian` for many states at once, with the rate itself:
    (S, ns), (S, ns, ns), (S, ns, dof).
    """
    if not _analytic(plant):
        raise ReplearnError(f"no analytical derivative for a {type(plant).__name__}")
    return _assemble(plant, x, u, _aba_derivatives(plant.robot, *_torque(plant, x, u)))


def _chain(
    h: float, stages: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """A and B of RK4 steps from dF/dx, dF/du at the four stages (the chain rule, batched)."""
    (_, dk1x, dk1u), (_, F2, U2), (_, F3, U3), (_, F4, U4) = stages
    eye = np.eye(dk1x.shape[1])
    dk2x = F2 @ (eye + 0.5 * h * dk1x)
    dk2u = F2 @ (0.5 * h * dk1u) + U2
    dk3x = F3 @ (eye + 0.5 * h * dk2x)
    dk3u = F3 @ (0.5 * h * dk2u) + U3
    dk4x = F4 @ (eye + h * dk3x)
    dk4u = F4 @ (h * dk3u) + U4
    A = eye + (h / 6.0) * (dk1x + 2.0 * (dk2x + dk3x) + dk4x)
    B = (h / 6.0) * (dk1u + 2.0 * (dk2u + dk3u) + dk4u)
    return A, B


def step_jacobians(
    plant: Plant, x: np.ndarray, u: np.ndarray, dt: float, method: str = "rk4"
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`step_jacobian` at every row of x (S, ns) and u (S, dof): A (S, ns, ns), B.

    Rigid and flexible plants: the RK4 stages one after the other over all rows, the chain
    rule batched. Other plants: :func:`fd_step_jacobian` row by row.
    """
    S, ns = x.shape
    if not _analytic(plant):
        A, B = np.empty((S, ns, ns)), np.empty((S, ns, u.shape[1]))
        for i in range(S):
            A[i], B[i] = fd_step_jacobian(plant, x[i], u[i], dt, method)
        return A, B
    eye = np.eye(ns)
    h = dt
    if method == "euler":
        half = ns // 2
        _, Fx, Fu = continuous_jacobians(plant, x, u)
        A, B = np.zeros((S, ns, ns)), np.zeros((S, ns, u.shape[1]))
        A[:, half:] = eye[half:] + h * Fx[:, half:]
        B[:, half:] = h * Fu[:, half:]
        A[:, :half] = eye[:half] + h * A[:, half:]
        B[:, :half] = h * B[:, half:]
        return A, B
    if method != "rk4":
        raise ReplearnError(f"no trial model for the integrator '{method}' (rk4 or euler).")
    stages = [continuous_jacobians(plant, x, u)]
    for c in (0.5, 0.5, 1.0):
        stages.append(continuous_jacobians(plant, x + c * h * stages[-1][0], u))
    return _chain(h, stages)


def midpoint_step_jacobians(
    plant: Plant, states: np.ndarray, commands: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """A and B of the RK4 steps of a trial with dF/dx, dF/du taken once per step, at its middle.

    Along states (N + 1, ns) and commands (N, dof) held over each step: F and F_u at
    ((x_i + x_{i+1}) / 2, u_i), and the RK4 step of the linear system they make, A = I + hF
    + (hF)^2 / 2 + (hF)^3 / 6 + (hF)^4 / 24, B = h (I + hF / 2 + (hF)^2 / 6 + (hF)^3 / 24)
    F_u. One Pinocchio call per step instead of :func:`step_jacobians`' four; the two differ
    by O(h^3) (measured along 2 s trials at 1 ms: 1e-6 of A - I and of B, rigid arms).
    Meant for smooth dynamics (a rigid robot); joint friction's kinks and stiff springs
    change within a step, where :func:`step_jacobians` follows them.
    """
    N = commands.shape[0]
    _, F, Fu = continuous_jacobians(plant, 0.5 * (states[:N] + states[1 : N + 1]), commands)
    eye = np.eye(F.shape[1])
    hF = dt * F
    T = eye + 0.25 * hF  # Horner: T = I + hF/2 (I + hF/3 (I + hF/4))
    T = eye + (hF / 3.0) @ T
    T = eye + (0.5 * hF) @ T
    return eye + hF @ T, dt * (T @ Fu)
