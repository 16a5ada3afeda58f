"""A robot pressing on a compliant wall (ch. 9): a start pressed into it and a line along it."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from replearn.errors import ReplearnError, ReplearnWarning, UnreachableError
from replearn.model.ik import conditioning, seeded_guesses, solve_pose
from replearn.model.robot import Robot
from replearn.motion.reference import Reference
from replearn.motion.trajectory import Trajectory, from_positions, rest_to_rest, time_grid
from replearn.plants.contact import ContactPlant, Wall
from replearn.scenarios.grammar import parse_wall
from replearn.scenarios.setup import Setup, largest_that_fits, size_by_reach

#: desired force when ``--force`` is not given with ``--wall``, N (the thesis's 10 N).
DEFAULT_FORCE = 10.0

#: sigma_min / sigma_max of the frame's position Jacobian (in the directions it can move)
#: below which a start posture counts as near a singularity (our choice).
WELL_CONDITIONED = 0.25

#: RK4 is stable for oscillations of frequency w while w dt < 2.8; we warn above this.
RK4_LIMIT = 2.5


def _holds_orientation(robot: Robot) -> bool:
    """Whether the IK also holds the frame's orientation (robots of 6 or more dofs)."""
    return robot.dof >= 6


def start_on_wall(
    robot: Robot,
    wall: Wall,
    frame: str,
    force: float,
    near: np.ndarray | None = None,
    *,
    tries: int = 12,
) -> np.ndarray:
    """A posture pressing ``force`` N into the wall, near ``near`` (default the reference).

    The frame goes to the point of the plane nearest its position at ``near``, pushed in by
    F / K_e. If that posture is close to a singularity (:data:`WELL_CONDITIONED`), seeded
    perturbations of ``near`` by 0.6 rad are tried too and the best conditioned posture is
    kept (our choice, as the constrained plant's start).

    Raises:
        UnreachableError: the surface is out of reach.
    """
    q_ref = robot.reference.copy() if near is None else np.asarray(near, float)
    p = robot.frame_position(q_ref, frame)
    target = p - wall.depth(p) * wall.normal + wall.depth_for(force) * wall.normal
    rotation = robot.frame_rotation(q_ref, frame) if _holds_orientation(robot) else None
    guesses = seeded_guesses(robot, q_ref, tries, box="finite")
    found = []
    last: UnreachableError | None = None
    for k, guess in enumerate(guesses):
        try:
            q = solve_pose(robot, frame, target, guess, rotation)
        except UnreachableError as exc:
            last = last or exc
            continue
        score = conditioning(robot, frame, q)
        if k == 0 and score >= WELL_CONDITIONED:
            return q
        found.append((score, -float(np.linalg.norm(q - q_ref)), k, q))
    if not found:
        raise UnreachableError(
            f"{robot.name}: the wall ({wall.describe()}) is out of reach near the reference "
            f"posture. {last or ''}"
        )
    return max(found, key=lambda item: item[:3])[3]


def path_trajectory(
    robot: Robot,
    frame: str,
    q0: np.ndarray,
    path: Callable[[np.ndarray], np.ndarray],
    duration: float,
    dt: float = 1e-3,
    name: str = "along-wall",
) -> Trajectory:
    """The joint motion whose frame follows ``path`` (t -> (samples, 3) positions, m).

    Each sample is solved by :func:`solve_pose` from the last one (from ``q0`` first), with
    the frame's orientation at ``q0`` held on robots of 6 or more dofs; velocities and
    accelerations are second-order central differences of the positions.

    Raises:
        UnreachableError: the path leaves the robot's reach or joint limits.
    """
    t = time_grid(duration, dt)
    targets = np.asarray(path(t), float)
    if targets.shape != (t.size, 3):
        raise ReplearnError(f"a path must give (samples, 3) positions; got {targets.shape}.")
    rotation = robot.frame_rotation(q0, frame) if _holds_orientation(robot) else None
    qs = np.empty((t.size, robot.dof))
    q = np.asarray(q0, float)
    for k, target in enumerate(targets):
        q = solve_pose(robot, frame, target, q, rotation)
        qs[k] = q
    return from_positions(t, qs, name)


def line_along_wall(
    robot: Robot,
    wall: Wall,
    frame: str,
    q0: np.ndarray,
    *,
    length: float | None = None,
    duration: float = 2.0,
    dt: float = 1e-3,
) -> Trajectory:
    """From the start A straight along the wall to B, at rest at both ends, at constant depth.

    The direction is the one along the wall in which the frame moves most easily at the
    start (the largest singular direction of its position Jacobian projected on the plane;
    for a thesis arm on a wall x = X_e, that is world z, the arm's y, as in the thesis's
    "from A to B along y"), oriented towards +x, +y, +z first. The phase is
    :func:`rest_to_rest`.

    Args:
        robot: the robot.
        wall: the surface it presses on.
        frame: the frame that presses.
        q0: the start posture (pressed into the wall), rad.
        duration: s.
        dt: s.
        length: |B - A|, m; default 15 % of the distance from the first joint to the frame,
            within [0.05, 0.3] m (our choice); halved up to three times if the line leaves
            the robot's reach or limits.

    Raises:
        UnreachableError: even the shortest line leaves the reach or the limits.
    """
    a = robot.frame_position(q0, frame)
    tangent = np.eye(3) - np.outer(wall.normal, wall.normal)
    U, s, _ = np.linalg.svd(tangent @ robot.frame_jacobian(q0, frame)[:3])
    direction = U[:, 0]
    lead = int(np.argmax(np.abs(direction) > 1e-9))
    direction = direction * np.sign(direction[lead])
    if length is None:
        length = size_by_reach(robot, q0, a, 0.15, 0.05, 0.3)
    if not length > 0:
        raise ReplearnError(f"the line's length must be > 0 m; got {length}.")

    def line(size: float) -> Trajectory:
        def path(t: np.ndarray) -> np.ndarray:
            return a + np.outer(rest_to_rest(t, duration), size * direction)

        return path_trajectory(robot, frame, q0, path, duration, dt, "along-wall")

    try:
        return largest_that_fits(length, line)
    except UnreachableError as exc:
        raise UnreachableError(
            f"{robot.name}: no line along the wall stays within reach and the joint limits "
            f"(length {exc})."
        ) from None


def wall_setup(
    robot: Robot,
    text: str | tuple[Wall, str | None],
    *,
    force: float | None = None,
    duration: float | None = None,
    dt: float = 1e-3,
) -> Setup:
    """The plant, motion and force of ``replearn run ROBOT --wall TEXT [--force F]``.

    The wall is :func:`~replearn.scenarios.grammar.parse_wall`'s (its text or what it returns).
    The start presses ``force`` N (default :data:`DEFAULT_FORCE`, 10 N, the thesis's) into it
    near the reference posture (:func:`start_on_wall`); the motion is :func:`line_along_wall`
    over ``duration`` (default 2 s), pressing the same force all along: the desired force is
    ``force`` on every sample (the contact phase is the whole trial).

    Raises:
        ReplearnError: a bad wall text or force, or a wall out of reach.
    """
    wall, frame = parse_wall(text) if isinstance(text, str) else text
    frame = frame or robot.ee_frame
    robot._frame_id(frame)  # a missing frame is refused here, with the robot's name
    value = DEFAULT_FORCE if force is None else float(force)
    if not 0 <= value < np.inf:
        raise ReplearnError(f"--force on a wall must be a finite force >= 0 N; got {force}.")
    q0 = start_on_wall(robot, wall, frame, value)
    traj = line_along_wall(
        robot, wall, frame, q0, duration=2.0 if duration is None else duration, dt=dt
    )
    plant = ContactPlant(robot, wall, frame)
    check_step(plant, q0, dt)
    reference = Reference(traj, np.full((traj.t.size, 1), value), plant.force_axes)
    return Setup(plant, reference)


def check_step(plant: ContactPlant, q: np.ndarray, dt: float) -> None:
    """Warn (ReplearnWarning) if the contact at posture q is too stiff for RK4 at dt."""
    w = plant.contact_frequency(q)
    if w * dt > RK4_LIMIT:
        warnings.warn(
            f"the wall bounces {plant.frame} at {w:.0f} rad/s: RK4 at dt = {dt:g} s is "
            f"unstable above {RK4_LIMIT / dt:.0f} rad/s. Use --dt {RK4_LIMIT / w:.1e} or less, "
            "or a softer wall (k=...).",
            ReplearnWarning,
            stacklevel=3,
        )
