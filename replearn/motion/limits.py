"""A user's motion checked against the URDF's limits before the first trial.

Positions against the joint range, velocities against the velocity limit, and the torque
the nominal model's inverse dynamics needs along the motion against the effort limit: the
first violation is one line naming the joint, the time and the amount.
"""

from __future__ import annotations

import numpy as np

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory

#: slack on position and velocity checks (rounding of a file's numbers).
TOLERANCE = 1e-9


def check_motion(trajectory: Trajectory, robot: Robot, model: Robot | None = None) -> None:
    """Refuse a motion that leaves the position range, or exceeds a velocity or effort limit.

    Args:
        trajectory: the desired motion.
        robot: the robot whose URDF limits apply.
        model: the nominal model whose inverse dynamics gives the torque (None: ``robot``).

    Raises:
        ReplearnError: one line: joint, time, value, limit and by how much.
    """
    trajectory.check_fits(robot)
    lim, t, who = robot.limits, trajectory.t, f"motion '{trajectory.name}'"
    names = robot.joint_names
    for label, values, low, high, unit in (
        ("position", trajectory.q, lim.lower, lim.upper, "rad"),
        ("velocity", trajectory.v, -lim.velocity, lim.velocity, "rad/s"),
    ):
        over = np.maximum(values - high, low - values)  # > 0 outside
        worst = np.unravel_index(int(np.argmax(over)), over.shape)
        if over[worst] > TOLERANCE * max(1.0, float(np.abs(values).max())):
            i, j = worst
            bound = high[j] if values[i, j] > high[j] else low[j]
            raise ReplearnError(
                f"{who} breaks the {label} limit of joint '{names[j]}' at t = {t[i]:.4f} s: "
                f"{values[i, j]:.4g} {unit} against {bound:.4g} {unit} (by "
                f"{over[worst]:.3g} {unit}); slow the motion or keep it inside the URDF's limits."
            )
    if not lim.has_effort:
        return
    model = model or robot
    torque = np.array(
        [
            model.inverse_dynamics(trajectory.q[i], trajectory.v[i], trajectory.a[i])
            for i in range(t.size)
        ]
    )
    over = np.abs(torque) - lim.effort
    i, j = np.unravel_index(int(np.argmax(over)), over.shape)
    if over[i, j] > 0:
        raise ReplearnError(
            f"{who} needs {torque[i, j]:.4g} N m at joint '{names[j]}' at t = {t[i]:.4f} s "
            f"(the model's inverse dynamics), above its effort limit {lim.effort[j]:.4g} N m "
            f"(by {over[i, j]:.3g} N m); slow the motion or lighten the load."
        )
