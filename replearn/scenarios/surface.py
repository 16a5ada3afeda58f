"""A robot held on a surface (ch. 5): starts on it and a closed curve traced on it."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from replearn.errors import ReplearnError, UnreachableError
from replearn.model.constraints import Constraint, FrameConstraint, Surface, position_jacobian
from replearn.model.ik import seeded_guesses
from replearn.model.reduced_form import ReducedForm
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory, from_positions, rest_to_rest, time_grid
from replearn.plants.constrained import ConstrainedPlant
from replearn.scenarios.grammar import parse_surface
from replearn.scenarios.setup import Setup, largest_that_fits, size_by_reach


def _motion_rank(robot: Robot, frame: str) -> int:
    """How many directions the frame's position can move in (2 for a planar arm)."""
    rng = np.random.default_rng(3)
    lo = np.where(np.isfinite(robot.limits.lower), robot.limits.lower, -np.pi)
    hi = np.where(np.isfinite(robot.limits.upper), robot.limits.upper, np.pi)
    ranks = []
    for _ in range(5):
        s = np.linalg.svd(position_jacobian(robot, rng.uniform(lo, hi), frame), compute_uv=False)
        ranks.append(int(np.sum(s > 1e-8 * max(s[0], 1e-12))))
    return max(ranks)


def _conditioning(robot: Robot, frame: str, q: np.ndarray, rank: int) -> float:
    """sigma_rank / sigma_1 of the frame's position Jacobian: 0 at a singular posture."""
    s = np.linalg.svd(position_jacobian(robot, q, frame), compute_uv=False)
    return float(s[rank - 1] / s[0]) if s[0] > 0 else 0.0


def starts_on_surface(
    constraint: FrameConstraint, near: np.ndarray | None = None, *, tries: int = 12
) -> list[np.ndarray]:
    """Postures on the surface near ``near`` (default the robot's reference), best first.

    Gauss-Newton (:meth:`~replearn.model.constraints.Constraint.solve`) from ``near`` and from
    seeded perturbations of it by 0.6 rad, within the joint limits. The posture reached from
    ``near`` itself comes first if it is well conditioned (sigma_min / sigma_max of the
    frame's position Jacobian >= 0.25; a straight two-link arm is not) and keeps 5 % of each
    joint's range from its limits; the others follow by that conditioning (our choices).

    Raises:
        ReplearnError: the surface is out of reach from near the posture.
    """
    robot = constraint.robot
    lim = robot.limits
    q_ref = robot.reference.copy() if near is None else np.asarray(near, float)
    rank = _motion_rank(robot, constraint.frame)
    span = np.where(np.isfinite(lim.upper - lim.lower), lim.upper - lim.lower, np.inf)
    guesses = seeded_guesses(robot, q_ref, tries)
    found = []
    first_error: UnreachableError | None = None
    for k, guess in enumerate(guesses):
        try:
            q = constraint.solve(guess, lower=lim.lower, upper=lim.upper)
        except UnreachableError as exc:
            first_error = first_error or exc
            continue
        if constraint.is_singular(q):
            continue
        bounded = np.isfinite(span)
        room = np.minimum(q - lim.lower, lim.upper - q)[bounded] / span[bounded]
        margin = float(np.min(room)) if room.size else 1.0
        score = _conditioning(robot, constraint.frame, q, rank) * (margin >= 0.05)
        preferred = k == 0 and score >= 0.25
        found.append((preferred, score, -k, q))
    if not found:
        raise UnreachableError(
            f"{robot.name}: the surface ({constraint.describe()}) is out of reach from near "
            f"the reference posture. {first_error or ''}"
        )
    return [item[3] for item in sorted(found, key=lambda item: item[:3], reverse=True)]


def start_on_surface(constraint: FrameConstraint, near: np.ndarray | None = None) -> np.ndarray:
    """The best posture of :func:`starts_on_surface`."""
    return starts_on_surface(constraint, near)[0]


def trajectory_along(
    constraint: FrameConstraint,
    q0: np.ndarray,
    path: Callable[[np.ndarray], np.ndarray],
    duration: float,
    dt: float = 1e-3,
    name: str = "on-surface",
) -> Trajectory:
    """A joint motion on the surface whose frame follows ``path`` as closely as it can.

    At each sample the free coordinates x_2 of the reduced form (:mod:`replearn.model.reduced_form`)
    are moved by minimum-norm Gauss-Newton steps to minimise |p(Q(0, x_2)) - path(t)|, from
    the last sample's solution: the frame stays exactly on the surface (|phi| < 1e-12), and
    it meets the path wherever the path lies on the surface within reach. Velocities and
    accelerations are second-order central differences of the positions.

    Args:
        constraint: the frame and surface.
        q0: start posture on the surface.
        path: t (steps + 1,) -> frame positions (steps + 1, 3), m.
        duration: s.
        dt: sample time, s.
        name: the trajectory's name.

    Raises:
        ReplearnError: the motion leaves the robot's reach or its joint limits.
    """
    robot = constraint.robot
    t = time_grid(duration, dt)
    targets = np.asarray(path(t), float)
    if targets.shape != (t.size, 3):
        raise ReplearnError(f"a path must give (steps + 1, 3) positions; got {targets.shape}.")
    rf = ReducedForm(constraint, q0)
    f = rf.free
    x2 = np.asarray(q0, float)[f].copy()
    qs = np.empty((t.size, robot.dof))
    for k, target in enumerate(targets):
        if k > 0 and _ill_conditioned(constraint.jacobian(qs[k - 1]), rf.constrained):
            # Omega is about to stop existing for these free joints: swap the partition.
            rf = ReducedForm(constraint, qs[k - 1])
            f = rf.free
            x2 = qs[k - 1][f].copy()
        for _ in range(100 if k == 0 else 20):
            q, J, T, _ = rf.transform(x2)
            Jr = position_jacobian(robot, q, constraint.frame) @ T[:, f]
            step = np.linalg.lstsq(Jr, target - constraint.position(q), rcond=1e-8)[0]
            # At most 0.2 rad at once: the first sample may start far from the path.
            step *= min(1.0, 0.2 / max(float(np.max(np.abs(step))), 1e-300))
            x2 = x2 + step
            if np.linalg.norm(step) < 1e-13:
                break
        qs[k] = rf.surface_posture(x2)
    lim = robot.limits
    if np.any(qs < lim.lower) or np.any(qs > lim.upper):
        raise UnreachableError(
            f"{robot.name}: the motion on the surface leaves the joint limits; use a "
            "smaller curve or another surface."
        )
    return from_positions(t, qs, name)


def _ill_conditioned(J: np.ndarray, constrained: np.ndarray, ratio: float = 0.3) -> bool:
    """Whether d phi / d q_1 is small against the whole J (a partition to swap)."""
    s1 = np.linalg.svd(J[:, constrained], compute_uv=False)[-1]
    return bool(s1 < ratio * np.linalg.svd(J, compute_uv=False)[-1])


#: a motion on the surface must stay this well conditioned (sigma_min / sigma_max of the
#: frame's position Jacobian; our choice), and below this fraction of the velocity limits.
CONDITIONING_ALONG, SPEED_FRACTION = 0.05, 0.5
#: rad/s where the URDF gives no velocity limit (our choice).
DEFAULT_SPEED_LIMIT = 6.0


def _check_motion(robot: Robot, frame: str, traj: Trajectory) -> None:
    """Refuse a motion that passes near a singularity or is too fast for the joints."""
    limit = np.where(np.isfinite(robot.limits.velocity), robot.limits.velocity, DEFAULT_SPEED_LIMIT)
    fast = np.abs(traj.v).max(axis=0) > SPEED_FRACTION * limit
    if np.any(fast):
        raise UnreachableError(
            f"the curve needs joint speeds above {SPEED_FRACTION:.0%} of the limits on "
            f"{[robot.joint_names[j] for j in np.flatnonzero(fast)]} (it passes near a "
            "singular posture)"
        )
    rank = _motion_rank(robot, frame)
    worst = min(_conditioning(robot, frame, q, rank) for q in traj.q[:: max(1, traj.steps // 100)])
    if worst < CONDITIONING_ALONG:
        raise UnreachableError(
            f"the curve passes near a singular posture (conditioning {worst:.3g})"
        )


def surface_curve(
    constraint: FrameConstraint,
    q0: np.ndarray,
    *,
    radius: float | None = None,
    duration: float = 2.0,
    dt: float = 1e-3,
) -> Trajectory:
    """A closed curve on the surface through the start, traced once, at rest at both ends.

    The curve is a circle of ``radius`` tangent to the surface at the start, in the plane of
    the two directions along the surface in which the frame moves most easily there
    (principal directions of its reduced Jacobian), projected onto the surface by
    :func:`trajectory_along`. Where the frame moves along one direction only (a planar arm
    on a line or circle), it goes out and back along it. The phase follows
    :func:`rest_to_rest` from 0 to 2 pi.

    Args:
        constraint: the frame and surface.
        q0: start posture on the surface.
        duration: s.
        dt: sample time, s.
        radius: m; default 25 % of the distance from the first joint to the frame, within
            [0.02, 0.15] m (our choice). Halved up to three times if the curve leaves the
            robot's reach or limits.

    Raises:
        ReplearnError: even the smallest curve leaves the reach or the limits.
    """
    robot = constraint.robot
    q0 = np.asarray(q0, float)
    p0 = constraint.position(q0)
    rf = ReducedForm(constraint, q0)
    _, _, T, _ = rf.transform(q0[rf.free])
    Jr = position_jacobian(robot, q0, constraint.frame) @ T[:, rf.free]
    U, s, _ = np.linalg.svd(Jr)
    e1 = U[:, 0]
    e2 = U[:, 1] if s.size > 1 and s[1] > 0.05 * s[0] else np.zeros(3)
    if radius is None:
        radius = size_by_reach(robot, q0, p0, 0.25, 0.02, 0.15)
    if not radius > 0:
        raise ReplearnError(f"the curve's radius must be > 0 m; got {radius}.")

    def curve(rho: float) -> Trajectory:
        def path(t: np.ndarray) -> np.ndarray:
            s_ = 2 * np.pi * rest_to_rest(t, duration)
            return p0 + rho * (np.outer(np.sin(s_), e1) + np.outer(1 - np.cos(s_), e2))

        traj = trajectory_along(constraint, q0, path, duration, dt, "surface-curve")
        _check_motion(robot, constraint.frame, traj)
        reached = np.array([constraint.position(q) for q in traj.q[:: max(1, traj.steps // 50)]])
        wanted = path(traj.t[:: max(1, traj.steps // 50)])
        # A planar arm cannot follow the circle's second direction (e2 = 0 then): only the
        # directions it moves in are checked.
        miss = np.max(np.abs((reached - wanted) @ np.stack([e1, e2]).T))
        if not miss < 0.2 * rho:
            raise UnreachableError(f"the frame misses the curve by {miss:.3g} m (out of reach)")
        return traj

    try:
        return largest_that_fits(radius, curve)
    except UnreachableError as exc:
        raise UnreachableError(
            f"{robot.name}: no curve on the surface ({constraint.describe()}) stays within "
            f"reach and the joint limits (radius {exc})."
        ) from None


def desired_force(constraint: Constraint, force: float | None, samples: int) -> np.ndarray:
    """lambda_d per sample, (samples, m): ``force`` N on the pressing equations, 0 elsewhere."""
    value = 0.0 if force is None else float(force)
    if not np.isfinite(value):
        raise ReplearnError(f"--force must be a finite number of N; got {force}.")
    return np.tile(value * constraint.pressing, (samples, 1))


def surface_setup(
    robot: Robot,
    text: str | tuple[Surface, str | None],
    *,
    force: float | None = None,
    duration: float | None = None,
    dt: float = 1e-3,
) -> Setup:
    """The plant, motion and force of ``replearn run ROBOT --constraint TEXT [--force F]``.

    The surface (the text of :func:`~replearn.scenarios.grammar.parse_surface`, e.g.
    ``plane:z=0.30`` or ``sphere:c=0.5,0,0.3:r=0.2``, or what it returns) is in the world frame,
    touched by the end-effector frame (or ``:frame=NAME``), and faces the robot's reference
    posture (the robot presses from the side it starts on). The start is on the surface near the
    reference posture (:func:`start_on_surface`); the motion is :func:`surface_curve` over
    ``duration`` (default 2 s); the desired force is ``force`` N (default 0: slide along the
    surface without pressing, our choice).

    Raises:
        ReplearnError: a bad surface text, a surface out of reach, or no curve within reach.
    """
    surface, frame = parse_surface(text) if isinstance(text, str) else text
    frame = frame or robot.ee_frame
    surface = surface.facing(robot.frame_position(robot.reference, frame))
    constraint = FrameConstraint(robot, surface, frame)
    T = 2.0 if duration is None else duration
    error: UnreachableError | None = None
    for q0 in starts_on_surface(constraint):
        try:
            traj = surface_curve(constraint, q0, duration=T, dt=dt)
            break
        except UnreachableError as exc:
            error = error or exc
    else:
        raise error  # type: ignore[misc]
    reference = Reference(
        traj, desired_force(constraint, force, traj.t.size), force_axes(constraint, traj)
    )
    return Setup(ConstrainedPlant(robot, constraint), reference)


def force_axes(constraint: FrameConstraint, traj: Trajectory) -> np.ndarray:
    """World direction of each measured force component along the motion, (N + 1, m, 3).

    The surface's unit normals at the frame on the desired motion: where the constraint
    force acts, for drawing it (:mod:`replearn.viz`).
    """
    robot, frame, rows = constraint.robot, constraint.frame, constraint.rows
    return np.stack(
        [constraint.surface.gradient(robot.frame_position(q, frame))[rows] for q in traj.q]
    )
