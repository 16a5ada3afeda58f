"""What the flexible-joint laws of ch. 6 share: K and J, the motor loop, the sliding errors.

The plant (6.1)-(6.2), in replearn's names (q the link, theta the motor angles):
``M q'' + C q' + g + K (q - theta) = 0`` and ``J theta'' - K (q - theta) = u``. Used by
:mod:`~replearn.controllers.flexible_singular`, :mod:`~replearn.controllers.flexible_nonsingular`
and :mod:`~replearn.controllers.flexible_adaptive` (and K, J by
:mod:`~replearn.controllers.neural_flexible`). Holds no law of its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from replearn.controllers.base import Task
from replearn.errors import ReplearnError
from replearn.model.gains import per_joint
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory
from replearn.options import Gain, Options, joints
from replearn.plants.base import Measurement
from replearn.plants.flexible import FlexibleJoints


@dataclass(frozen=True)
class JointKnowledgeOptions(Options):
    """What a law believes the flexible joints' K and J are (else the plant's, ``Task.plant``)."""

    owner = "controller (flexible joints)"

    stiffness: Gain | None = joints(
        None, unit="N m/rad", help="joint stiffness K", equation="(6.1)",
        auto="the plant's (Task.plant)",
    )  # fmt: skip
    motor_inertia: Gain | None = joints(
        None, unit="kg m^2", help="motor inertia J", equation="(6.2)",
        auto="the plant's (Task.plant)",
    )  # fmt: skip


@dataclass(frozen=True)
class FlexibleOptions(JointKnowledgeOptions):
    """The motor-loop gain and the link error gain of every ch. 6 law."""

    owner = "controller 'flexible-*'"

    kd: Gain | None = joints(
        None, unit="N m s/rad", help="motor-loop gain Kd", equation="(6.13)",
        auto="MOTOR_LOOP J / dt (0.5 J / dt)",
    )  # fmt: skip
    lambda1: Gain = joints(
        2.5, unit="1/s", help="link error gain lambda1 of r1 = e1' + lambda1 e1 (the thesis's "
        "2.5)", equation="(6.3)",
    )  # fmt: skip


#: default motor-loop gain Kd = MOTOR_LOOP * J / dt (our choice): with the thesis's
#: Kd = 5 N m s/rad on J~ = 0.005 kg m^2 at dt = 1 ms, Kd dt / J~ = 1; half of that keeps the
#: sampled motor loop stable with J up to 4 times smaller than believed.
MOTOR_LOOP = 0.5


def joint_knowledge(
    task: Task,
    stiffness: float | Sequence[float] | None,
    motor_inertia: float | Sequence[float] | None,
    law: str,
) -> tuple[np.ndarray, np.ndarray]:
    """What the law believes K (N m/rad) and J (kg m^2) are, per joint.

    Taken from the options if given, else from the plant's
    :class:`~replearn.plants.flexible.FlexibleJoints` in ``task.plant`` (what the datasheet
    says; a case gives its estimates there).

    Raises:
        ReplearnError: neither says, with how to give them.
    """
    n = task.model.dof
    out = []
    for name, value in (("stiffness", stiffness), ("motor_inertia", motor_inertia)):
        if value is None:
            known = task.plant if isinstance(task.plant, FlexibleJoints) else None
            value = getattr(known, name, None)
        if value is None:
            raise ReplearnError(
                f"controller '{law}' needs a value of {name} (K in N m/rad, J in kg m^2) for "
                f"the flexible joints: pass --gain {name}=VALUE (one, or one per joint) or "
                "give the plant's FlexibleJoints in the Task (Task(..., plant=...))."
            )
        out.append(per_joint(value, n, name))
    return out[0], out[1]


def motor_loop_gain(
    kd: float | Sequence[float] | None, motor_inertia: np.ndarray, dt: float
) -> np.ndarray:
    """Kd per joint, N m s/rad: ``kd`` if given, else ``MOTOR_LOOP * J / dt``."""
    if kd is None:
        return MOTOR_LOOP * motor_inertia / dt
    return per_joint(kd, motor_inertia.size, "kd")


def check_motor_measured(y: Measurement, law: str) -> None:
    """Raise a ReplearnError if ``y`` has no motor positions and velocities."""
    if y.motor_q is None or y.motor_v is None:
        raise ReplearnError(
            f"controller '{law}' needs the motor positions and velocities of a "
            "flexible-joint plant; this plant does not measure them."
        )


def sliding_errors(
    trajectory: Trajectory,
    i: int,
    y: Measurement,
    lambda1: np.ndarray,
    lambda2: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """v1, v1', r1 = q' - v1 of the link (6.3) and v2', r2 = theta' - v2 of the motor (6.4).

    v1 = q_d' - lambda1 (q - q_d), v2 = q_d' - lambda2 (theta - q_d), at sample i (rad/s,
    rad/s^2); ``y`` must hold the motor's theta, theta' (:func:`check_motor_measured`).
    """
    qd, vd, ad = trajectory.q[i], trajectory.v[i], trajectory.a[i]
    v1 = vd - lambda1 * (y.q - qd)
    a1 = ad - lambda1 * (y.v - vd)
    r1 = y.v - v1
    v2 = vd - lambda2 * (y.motor_q - qd)
    a2 = ad - lambda2 * (y.motor_v - vd)
    r2 = y.motor_v - v2
    return v1, a1, r1, a2, r2


def link_torque(
    model: Robot, q: np.ndarray, v: np.ndarray, v1: np.ndarray, a1: np.ndarray
) -> np.ndarray:
    """Y1 theta1 = M(q) v1' + C(q, q') v1 + g(q) of (6.6) on ``model``, N m.

    C(q, q') v1 with the Christoffel C (the one Pinocchio's RNEA holds, for which M' - 2C is
    skew) by polarisation of RNEA's quadratic velocity term:
    C(q, a) b = [h(a + b) - h(a - b)] / 4, h(w) = C(q, w) w.
    """
    z = np.zeros_like(q)
    quad = model.inverse_dynamics(q, v + v1, z) - model.inverse_dynamics(q, v - v1, z)
    return model.inverse_dynamics(q, z, a1) + 0.25 * quad


def link_regressor(
    model: Robot, q: np.ndarray, v: np.ndarray, v1: np.ndarray, a1: np.ndarray
) -> np.ndarray:
    """Y1 of (6.6) with Y1 theta = M v1' + C(q, q') v1 + g for Pinocchio's parameters theta.

    (dof, 10 bodies): the joint-torque regressor, polarised as in :func:`link_torque`.
    """
    z = np.zeros_like(q)
    quad = model.regressor(q, v + v1, z) - model.regressor(q, v - v1, z)
    return model.regressor(q, z, a1) + 0.25 * quad
