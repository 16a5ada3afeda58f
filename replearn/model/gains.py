"""Gains per joint: validation, and defaults scaled to the robot so that no tuning is needed."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.robot import Robot


def per_joint(
    value: float | Sequence[float] | np.ndarray,
    dof: int,
    name: str,
    *,
    positive: bool = True,
    allow_zero: bool = False,
) -> np.ndarray:
    """A gain as one value per joint, from a scalar or a sequence of length ``dof``.

    Raises:
        ReplearnError: wrong length, not finite, or not positive (non-negative with
            ``allow_zero``).
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(dof, float(arr))
    if arr.shape != (dof,):
        raise ReplearnError(
            f"gain {name} needs one value per joint ({dof}) or a single value; got "
            f"{arr.size} values."
        )
    if not np.all(np.isfinite(arr)):
        raise ReplearnError(f"gain {name} has a NaN or infinite value: {arr.tolist()}.")
    if positive:
        bad = arr < 0 if allow_zero else arr <= 0
        if np.any(bad):
            sign = ">= 0" if allow_zero else "> 0"
            raise ReplearnError(f"gain {name} must be {sign} on every joint; got {arr.tolist()}.")
    return arr


def joint_inertia(model: Robot, q: np.ndarray) -> np.ndarray:
    """The inertia each joint sees at q, diag M(q) (kg m^2, or kg for prismatic joints).

    Used to scale default gains: kp = w^2 M_ii and kd = 2 zeta w M_ii give every joint
    roughly the same bandwidth w whatever its size.
    """
    return np.diag(model.mass_matrix(q)).copy()


def default_pd(
    model: Robot, q: np.ndarray, bandwidth: float = 10.0, damping: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) per joint for a closed-loop bandwidth (rad/s) and damping ratio."""
    m = joint_inertia(model, q)
    return bandwidth**2 * m, 2.0 * damping * bandwidth * m


def inertia_along(model: Robot, q: np.ndarray, samples: int = 21) -> np.ndarray:
    """The largest inertia each joint sees along the motion q (steps + 1, dof), diag M.

    Gains are scaled by it (our choice) rather than by the inertia at the start: on an arm
    whose light joints carry the others (a wrist, the Kinova's first joint) the inertia
    seen changes several-fold along the motion, and gains set at a light posture leave the
    joint with a fraction of the intended bandwidth where it is heavy.
    """
    rows = np.linspace(0, len(q) - 1, min(samples, len(q))).round().astype(int)
    return np.max([joint_inertia(model, q[i]) for i in rows], axis=0)


def sampled_loop_radius(
    M: np.ndarray,
    kp: np.ndarray,
    kv: np.ndarray,
    ka: np.ndarray | None,
    dt: float,
    samples: int = 50,
) -> float:
    """Largest spectral radius of the sampled error loop of a feedback law on the inertia M.

    The loop is M e'' = u, u_k = -kp e_k - kv e'_k - ka (e'_k - e'_{k-1}) / dt held over each
    step (exact for a held command on a constant inertia), with M = M~(q_d(t)) frozen at
    ``samples`` times along the motion. Below 1 is necessary for the trial not to blow up;
    as dt -> 0 the acceleration term alone decides: spectral radius of M^-1 ka below 1.

    Args:
        M: nominal inertia along the motion, (N, dof, dof).
        kp: position gain per joint (diagonal), (dof,).
        kv: velocity gain per joint (diagonal), (dof,).
        ka: gain on the backward-differenced acceleration, (N, dof, dof), or None.
        dt: sample time, s.
        samples: how many times along the motion to test.
    """
    return sampled_loop_mode(M, kp, kv, ka, dt, samples)[0]


def sampled_loop_mode(
    M: np.ndarray,
    kp: np.ndarray,
    kv: np.ndarray,
    ka: np.ndarray | None,
    dt: float,
    samples: int = 50,
) -> tuple[float, np.ndarray]:
    """The spectral radius of :func:`sampled_loop_radius` and each joint's share of its mode.

    Same loop and arguments. The share of joint j is |z_e'j| / max_i |z_e'i| of the velocity
    part of the eigenvector z of the largest eigenvalue (at the time along the motion where
    it is largest): 1 for the joint that moves most in the mode, (dof,).
    """
    n = M.shape[1]
    eye, zero = np.eye(n), np.zeros((n, n))
    radius, share = 0.0, np.ones(n)
    for i in np.unique(np.linspace(0, M.shape[0] - 1, samples).astype(int)):
        Minv = np.linalg.inv(M[i])
        Ka = zero if ka is None else ka[i] / dt
        # u = G z with z = (e, e', e'_prev)
        G = np.hstack([-np.diag(kp), -np.diag(kv) - Ka, Ka])
        A = np.vstack(
            [
                np.hstack([eye, dt * eye, zero]) + 0.5 * dt**2 * Minv @ G,
                np.hstack([zero, eye, zero]) + dt * Minv @ G,
                np.hstack([zero, eye, zero]),
            ]
        )
        values, vectors = np.linalg.eig(A)
        k = int(np.argmax(np.abs(values)))
        if abs(values[k]) > radius:
            radius = float(abs(values[k]))
            moves = np.abs(vectors[n : 2 * n, k])
            share = moves / moves.max() if moves.max() > 0 else np.ones(n)
    return radius, share


#: the gain margin a model-chosen feedback keeps in the sampled loop (our choice): its gains
#: could be 1.5 times larger (a 33 % lighter true inertia) and the loop still be stable.
SAMPLED_GAIN_MARGIN = 1.5


def sampled_scale(
    M: np.ndarray,
    kp: np.ndarray,
    kv: np.ndarray,
    ka: np.ndarray | None,
    dt: float,
    margin: float = SAMPLED_GAIN_MARGIN,
    step: float = 0.8,
    least: float = 0.05,
) -> float:
    """The factor (1, or lowered by ``step`` at a time) that keeps the sampled loop's margin.

    1 when the loop of :func:`sampled_loop_radius` with every gain times ``margin`` has a
    spectral radius below 1; else the largest ``step`` ** k (down to ``least``) for which the
    scaled gains pass. Gains scaled by diag M ignore the coupling: on the xArm7 standing
    upright its coaxial joints 1 and 3 share a small combined inertia, whose mode is much
    faster than the bandwidth each joint was given.
    """
    scale = 1.0
    while scale > least:
        s = margin * scale
        if sampled_loop_radius(M, s * kp, s * kv, None if ka is None else s * ka, dt) < 1.0:
            return scale
        scale *= step
    return scale


def gravity_stiffness_along(model: Robot, q: np.ndarray, samples: int = 21) -> np.ndarray:
    """The largest gravity stiffness each joint sees along the motion q, N m/rad (or N/m).

    K_g,j = d g_j / d q_j, the diagonal of the Jacobian of the gravity torque g(q) of (4.1)
    (:meth:`Robot.gravity_jacobian`), at ``samples`` postures of q (steps + 1, dof); the
    largest value per joint. With M e'' + g(q) = u, near q_d gravity adds K_g e to the
    feedback's stiffness: positive where it pulls the joint back to the posture (a hanging
    link), negative where it pushes it away (a link above its joint).
    """
    rows = np.linspace(0, len(q) - 1, min(samples, len(q))).round().astype(int)
    return np.max([np.diag(model.gravity_jacobian(q[i])) for i in rows], axis=0)


#: the largest Kv dt / J of the default spring damping (our choice): a velocity feedback
#: held over a sample is unstable beyond Kv dt / J = 2; half of the ch. 6 laws' margin.
SAMPLED_DAMPING = 0.5


def spring_damping(stiffness: np.ndarray, motor_inertia: np.ndarray, dt: float) -> np.ndarray:
    """Kv per joint, N m s/rad: 2 sqrt(K J), critical damping of (10.4), at most 0.5 J / dt.

    Our choice. The cap only acts on very stiff joints (sqrt(K / J) dt > 0.25), where a
    critically damping Kv held over the sample time dt (s) would make the motor loop unstable.
    """
    return np.minimum(
        2.0 * np.sqrt(stiffness * motor_inertia), SAMPLED_DAMPING * motor_inertia / dt
    )
