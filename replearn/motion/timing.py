"""Waypoints timed within the URDF's limits: ruckig, rest to rest from one waypoint to the next.

Why ruckig (and not toppra): a waypoint file is a pick-and-place style list of postures at
which the arm stops, and ruckig's community edition times exactly that: a time-optimal,
jerk-limited, all-joints-synchronised motion between two states at rest within velocity,
acceleration and jerk bounds. Its accelerations are continuous (a bounded jerk), so the
torque a learning law must find has no jumps; toppra's time-optimal path parameterisation
is bang-bang in the path acceleration (torque steps at every switch) and needs a geometric
path through the waypoints first. The motion is sampled at the trial's dt directly.

Bounds: velocity ``velocity_scale`` (default 0.5) times the URDF's limit; acceleration
(our choice, the URDF gives none) ``acceleration_per_velocity`` (default 2 /s) times that
velocity bound, i.e. full speed within half a second; jerk 10 /s times the acceleration bound.
"""

from __future__ import annotations

import numpy as np

from replearn.errors import ReplearnError, optional_import
from replearn.model.robot import Robot
from replearn.motion.trajectory import Trajectory

#: the fraction of the URDF's velocity limit the timed motion may reach.
VELOCITY_SCALE = 0.5
#: acceleration bound per unit of velocity bound, 1/s (our choice).
ACCELERATION_PER_VELOCITY = 2.0
#: jerk bound per unit of acceleration bound, 1/s (our choice).
JERK_PER_ACCELERATION = 10.0
#: the speed bound of a joint whose URDF gives no velocity limit, rad/s (or m/s).
FALLBACK_VELOCITY = 1.0


def time_waypoints(
    robot: Robot,
    waypoints: np.ndarray,
    dt: float,
    *,
    velocity_scale: float = VELOCITY_SCALE,
    acceleration_per_velocity: float = ACCELERATION_PER_VELOCITY,
    name: str = "waypoints",
    max_samples: int | None = None,
) -> Trajectory:
    """A motion through ``waypoints`` (rows of joint positions), at rest at each, on t = k dt.

    ``max_samples``: refuse a timed motion of more samples (None: no cap).

    Raises:
        ReplearnError: fewer than two waypoints, a wrong number of columns, a value that is
            not finite, ruckig could not time a segment, or above ``max_samples``.
    """
    ruckig = optional_import("ruckig", "motion", "--motion with waypoints")
    InputParameter, Result, Ruckig = ruckig.InputParameter, ruckig.Result, ruckig.Ruckig
    RuckigTrajectory = ruckig.Trajectory

    w = np.asarray(waypoints, float)
    n = robot.dof
    if w.ndim != 2 or w.shape[1] != n or w.shape[0] < 2:
        raise ReplearnError(
            f"waypoints '{name}': need at least two rows of {n} joint positions "
            f"({', '.join(robot.joint_names)}); got shape {w.shape}."
        )
    if not np.all(np.isfinite(w)):
        raise ReplearnError(f"waypoints '{name}': every position is a finite number (rad).")
    if not 0 < velocity_scale <= 1:
        raise ReplearnError(f"velocity_scale is a fraction in (0, 1]; got {velocity_scale}.")
    vmax = np.where(np.isfinite(robot.limits.velocity), robot.limits.velocity, FALLBACK_VELOCITY)
    vmax = velocity_scale * vmax
    amax = acceleration_per_velocity * vmax
    jmax = JERK_PER_ACCELERATION * amax
    otg = Ruckig(n)
    segments = []
    for k in range(len(w) - 1):
        inp = InputParameter(n)
        inp.current_position = list(w[k])
        inp.current_velocity = [0.0] * n
        inp.current_acceleration = [0.0] * n
        inp.target_position = list(w[k + 1])
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n
        inp.max_velocity = list(vmax)
        inp.max_acceleration = list(amax)
        inp.max_jerk = list(jmax)
        traj = RuckigTrajectory(n)
        result = otg.calculate(inp, traj)
        if result not in (Result.Working, Result.Finished):
            raise ReplearnError(
                f"waypoints '{name}': ruckig could not time segment {k + 1} ({result})."
            )
        segments.append(traj)
    ends = np.cumsum([s.duration for s in segments])
    starts = np.concatenate([[0.0], ends[:-1]])
    if max_samples is not None and not ends[-1] / dt <= max_samples:
        raise ReplearnError(
            f"waypoints '{name}': the timed motion lasts {ends[-1]:.4g} s, {ends[-1] / dt:.3g} "
            f"samples at dt {dt:g} s, above the cap of {max_samples}; use a larger dt or "
            "raise the cap (--max-samples)."
        )
    steps = max(int(np.ceil(ends[-1] / dt - 1e-9)), 2)
    t = np.arange(steps + 1) * dt
    q, v, a = (np.empty((t.size, n)) for _ in range(3))
    for i, ti in enumerate(t):
        k = min(int(np.searchsorted(ends, ti, side="right")), len(segments) - 1)
        local = min(ti - starts[k], segments[k].duration)
        pos, vel, acc = segments[k].at_time(local)
        q[i], v[i], a[i] = pos, vel, acc
    return Trajectory(t, q, v, a, name)
