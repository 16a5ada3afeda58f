"""A robot pressing on a compliant surface: the environment of the thesis's (9.6), (9.20).

The environment is a half-space (a wall, a table top) bounded by a plane through ``X_e``
with unit normal n pointing into the solid. A frame of the robot (the end effector by
default) that is inside, at depth d = n . (p - X_e) > 0, is pushed back along -n with

    F = K_e d + B_e d'   (clipped at 0: a surface pushes, it never pulls)      (9.20)

and feels nothing outside. The thesis's (9.20) is the case n = +x, B_e = 0:
F_e = K_e (x - X_e) for x > X_e. On the robot this is the generalised force -J^T n F of
(9.6), M q'' + h = u - J^T F_e, with J the frame's position Jacobian. The surface is
frictionless (the thesis models none; our reading). B_e, the surface's damping, is our
addition (0 by default, as in the thesis).

The plant measures q, q' and the normal force F (N, >= 0), as a one-entry ``force``: the
force the frame exerts on the surface, what a force sensor at the wrist reads along n.

:func:`setup_from_option` builds the plant, a start pressed into the surface and a motion
along it from the ``--wall`` text of ``replearn run`` (syntax: :func:`parse_wall`). The
desired force is the same on every sample and the start is already pressed to it, so the
contact phase is the whole trial and the force metrics need no ``force_mask``.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError, ReplearnWarning
from replearn.plants.base import Measurement, Plant
from replearn.robot import Robot
from replearn.setup import Setup
from replearn.trajectory import Trajectory, from_positions, rest_to_rest, time_grid

#: K_e when the ``--wall`` text gives none, N/m (our choice: a stiff rubber pad; 10 N
#: presses it 1 mm). The thesis does not give its K_e.
DEFAULT_STIFFNESS = 1e4

#: desired force when ``--force`` is not given with ``--wall``, N (the thesis's 10 N).
DEFAULT_FORCE = 10.0

#: sigma_min / sigma_max of the frame's position Jacobian (in the directions it can move)
#: below which a start posture counts as near a singularity (our choice).
WELL_CONDITIONED = 0.25

#: RK4 is stable for oscillations of frequency w while w dt < 2.8; we warn above this.
RK4_LIMIT = 2.5

#: how far the frame must be from the desired path for the IK to count as failed, m.
_IK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Wall:
    """A compliant half-space: the plane n . (p - point) = 0, solid where n . (p - point) > 0.

    Attributes:
        point: a point of the plane (the thesis's X_e), world frame, m.
        normal: unit normal pointing into the solid (the direction the frame presses).
        stiffness: K_e, N/m, > 0.
        damping: B_e, N s/m, >= 0 (our addition; the thesis has none).
    """

    point: np.ndarray
    normal: np.ndarray
    stiffness: float = DEFAULT_STIFFNESS
    damping: float = 0.0

    def __post_init__(self) -> None:
        point = np.asarray(self.point, float)
        normal = np.asarray(self.normal, float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ReplearnError(f"a wall's point must be three finite numbers (m); got {point}.")
        if normal.shape != (3,) or not np.all(np.isfinite(normal)) or not normal.any():
            raise ReplearnError(
                f"a wall's normal must be three finite numbers, not all 0; got {normal}."
            )
        if not 0 < self.stiffness < np.inf:
            raise ReplearnError(f"a wall's stiffness K_e must be > 0 N/m; got {self.stiffness}.")
        if not 0 <= self.damping < np.inf:
            raise ReplearnError(f"a wall's damping B_e must be >= 0 N s/m; got {self.damping}.")
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal / np.linalg.norm(normal))
        object.__setattr__(self, "stiffness", float(self.stiffness))
        object.__setattr__(self, "damping", float(self.damping))

    def depth(self, p: np.ndarray) -> float:
        """How far p is inside the solid, m (< 0 outside)."""
        return float(self.normal @ (p - self.point))

    def force(self, depth: float, rate: float = 0.0) -> float:
        """The normal force at a depth (m) moving inwards at ``rate`` (m/s), N, >= 0 (9.20)."""
        if depth <= 0.0:
            return 0.0
        return max(0.0, self.stiffness * depth + self.damping * rate)

    def depth_for(self, force: float) -> float:
        """The depth at rest that gives ``force`` N, m (F / K_e)."""
        return float(force) / self.stiffness

    def with_stiffness(self, stiffness: float) -> Wall:
        """The same plane with another K_e (N/m)."""
        return Wall(self.point, self.normal, stiffness, self.damping)

    def describe(self) -> str:
        """One line: the plane, its normal, K_e and B_e."""
        return (
            f"wall through {np.round(self.point, 4).tolist()} pressed along "
            f"{np.round(self.normal, 4).tolist()}, K_e = {self.stiffness:g} N/m, "
            f"B_e = {self.damping:g} N s/m"
        )


def normal_mass(robot: Robot, frame: str, q: np.ndarray, normal: np.ndarray) -> float:
    """The mass a frame's motion along ``normal`` feels at q, 1 / (n^T J M^-1 J^T n), kg.

    Infinite where the frame cannot move along the normal.
    """
    Jn = np.asarray(normal, float) @ robot.frame_jacobian(q, frame)[:3]
    mobility = float(Jn @ np.linalg.solve(robot.mass_matrix(q), Jn))
    return 1.0 / mobility if mobility > 1e-300 else np.inf


class ContactPlant(Plant):
    """A rigid robot whose frame may press on a :class:`Wall`; it measures q, q' and F.

    Args:
        robot: the true robot.
        wall: the compliant surface.
        frame: the frame that touches it (default the robot's end effector).
    """

    def __init__(self, robot: Robot, wall: Wall, frame: str | None = None) -> None:
        self.robot = robot
        self.wall = wall
        self.frame = frame or robot.ee_frame
        self._fid = robot._frame_id(self.frame)
        self._n = robot.dof
        self._model, self._data = robot.model, robot.data
        self._cfg = robot.configuration if robot.model.nq != robot.dof else None
        self._point, self._normal = wall.point, wall.normal

    def __repr__(self) -> str:
        return f"ContactPlant({self.robot.name!r}, {self.wall.describe()}, frame={self.frame!r})"

    @property
    def kind(self) -> str:
        """'contact'."""
        return "contact"

    @property
    def info(self) -> dict[str, object]:
        """What a controller may know: the wall (its plane and K_e) and the frame touching it.

        ``force_axes`` is the world direction of the measured force (the normal), (1, 3).
        """
        return {
            "wall": self.wall,
            "frame": self.frame,
            "surface": self.wall.describe(),
            "force_axes": [self.wall.normal.tolist()],
        }

    def initial_state(
        self, q0: np.ndarray, v0: np.ndarray, a0: np.ndarray | None = None
    ) -> np.ndarray:
        """X = (q0, q0')."""
        return np.concatenate([q0, v0]).astype(float)

    def _contact(self, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray | None]:
        """(F, J^T n) at (q, q'): the normal force (N) and its direction in joint space."""
        cfg = q if self._cfg is None else self._cfg(q)
        model, data, fid = self._model, self._data, self._fid
        pin.forwardKinematics(model, data, cfg)
        p = pin.updateFramePlacement(model, data, fid).translation
        depth = self._normal @ (p - self._point)
        if depth <= 0.0:
            return 0.0, None
        Jp = pin.computeFrameJacobian(model, data, cfg, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        Jn = self._normal @ Jp
        return self.wall.force(float(depth), float(Jn @ v)), Jn

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(q', q'') under u and the wall's push -J^T n F (9.6)."""
        n = self._n
        q, v = x[:n], x[n:]
        force, Jn = self._contact(q, v)
        tau = u if Jn is None else u - force * Jn
        cfg = q if self._cfg is None else self._cfg(q)
        out = np.empty(2 * n)
        out[:n] = v
        out[n:] = pin.aba(self._model, self._data, cfg, v, tau)
        return out

    def contact_force(self, x: np.ndarray) -> float:
        """The normal force F in state x, N."""
        n = self._n
        return self._contact(x[:n], x[n:])[0]

    def measure(self, x: np.ndarray, u: np.ndarray) -> Measurement:
        """Link q, q' and the normal force (1,), N."""
        n = self._n
        return Measurement(x[:n].copy(), x[n:].copy(), force=np.array([self.contact_force(x)]))

    def with_robot(self, robot: Robot) -> ContactPlant:
        """The same wall and frame around another robot (another payload)."""
        return ContactPlant(robot, self.wall, self.frame)

    def with_wall(self, wall: Wall) -> ContactPlant:
        """The same robot and frame pressing on another wall (another K_e, say)."""
        return ContactPlant(self.robot, wall, self.frame)

    def contact_frequency(self, q: np.ndarray) -> float:
        """sqrt(K_e / m_n), rad/s: how fast the frame bounces on the wall at posture q.

        A fixed-step integrator needs this times dt to stay small (RK4: below about 2.8).
        """
        m = normal_mass(self.robot, self.frame, q, self._normal)
        return float(np.sqrt(self.wall.stiffness / m))


# -- the --wall text ----------------------------------------------------------------------------
_AXES = {"x": 0, "y": 1, "z": 2}

WALL_SYNTAX = (
    "It takes a plane and options separated by ':': 'x=0.5' or 'x>0.5' (the solid fills "
    "x > 0.5 m, pressed along +x, the thesis's (9.20)), 'z<0.3' (a table top at z = 0.3 m, "
    "pressed along -z), or 'plane:n=NX,NY,NZ:p=P' (n points into the solid; p a point "
    "PX,PY,PZ of the plane or its offset n . p, m); options k=K_e (N/m, default "
    f"{DEFAULT_STIFFNESS:g}), d=B_e (N s/m, default 0), frame=NAME (default the end effector). "
    "World frame; a thesis arm's plane is world x-z"
)


def _bad(problem: str) -> ReplearnError:
    """The error of a bad ``--wall`` text: what is wrong, then the syntax."""
    return ReplearnError(f"--wall: {problem}. {WALL_SYNTAX}.")


def _numbers(text: str, what: str) -> list[float]:
    try:
        values = [float(s) for s in text.split(",")]
    except ValueError:
        raise _bad(f"{what} '{text}' is not a number") from None
    if not all(np.isfinite(values)):
        raise _bad(f"{what} '{text}' must be finite")
    return values


def parse_wall(text: str) -> tuple[Wall, str | None]:
    """The wall and the frame (None: the end effector) of a ``--wall`` text.

    Syntax (all in the world frame, m; a thesis arm's plane is world x-z, so the arm's
    y is world z): ``AXIS=VALUE`` or ``AXIS>VALUE`` (the solid fills AXIS > VALUE, pressed
    along +AXIS: (9.20) with X_e = VALUE), ``AXIS<VALUE`` (the solid fills AXIS < VALUE,
    pressed along -AXIS: a table top), or ``plane:n=NX,NY,NZ:p=P`` with n into the solid and
    P a point ``PX,PY,PZ`` of the plane or its offset n . p. Then options ``k=K_e`` (N/m),
    ``d=B_e`` (N s/m), ``frame=NAME``. Examples: ``x=0.7``, ``x>0.7:k=5e4``, ``z<0.3:d=20``,
    ``plane:n=1,0,-1:p=0.6,0,0``.

    Raises:
        ReplearnError: anything else, with the syntax.
    """
    parts = [s.strip() for s in str(text).split(":")]
    if not parts or not parts[0]:
        raise _bad("it is empty")
    head, rest = parts[0], parts[1:]
    options: dict[str, str] = {}
    for item in rest:
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not value or key not in ("n", "p", "k", "d", "frame"):
            raise _bad(f"cannot read '{item}' in '{text}'")
        if key in options:
            raise _bad(f"'{key}' is given twice in '{text}'")
        options[key] = value
    if head == "plane":
        if "n" not in options or "p" not in options:
            raise _bad(f"'plane' needs n=... and p=...; got '{text}'")
        normal = np.array(_numbers(options["n"], "the normal"))
        if normal.size != 3 or not normal.any():
            raise _bad("the normal needs three numbers, not all 0")
        normal = normal / np.linalg.norm(normal)
        p = _numbers(options["p"], "the point")
        if len(p) == 1:
            point = p[0] * normal
        elif len(p) == 3:
            point = np.array(p)
        else:
            raise _bad(f"p needs one or three numbers; got '{p}'")
    else:
        if "n" in options or "p" in options:
            raise _bad(f"n= and p= go with 'plane'; got '{text}'")
        found = re.fullmatch(r"\s*([xyzXYZ])\s*([<>=])\s*(\S+)\s*", head)
        if not found:
            raise _bad(f"cannot read '{head}' in '{text}'")
        axis, op, value = found.groups()
        offset = _numbers(value, "the plane's position")
        if len(offset) != 1:
            raise _bad(f"'{head}' needs one number")
        axis = axis.lower()
        normal = np.zeros(3)
        normal[_AXES[axis]] = -1.0 if op == "<" else 1.0
        point = np.zeros(3)
        point[_AXES[axis]] = offset[0]
    stiffness = _numbers(options.get("k", str(DEFAULT_STIFFNESS)), "k")
    damping = _numbers(options.get("d", "0"), "d")
    if len(stiffness) != 1 or len(damping) != 1:
        raise _bad("k and d take one number each")
    if not stiffness[0] > 0 or not damping[0] >= 0:
        raise _bad(f"k must be > 0 and d >= 0; got '{text}'")
    return Wall(point, normal, stiffness[0], damping[0]), options.get("frame")


# -- a start pressed into the wall and a motion along it ---------------------------------------
def conditioning(robot: Robot, frame: str, q: np.ndarray) -> float:
    """sigma_min / sigma_max of the frame's position Jacobian in the directions it moves.

    The planar arm's position moves in two directions only (its plane); the directions it
    never moves in are left out, so 0 means singular and 1 isotropic.
    """
    s = np.linalg.svd(robot.frame_jacobian(q, frame)[:3], compute_uv=False)
    s = s[s > 1e-6 * max(s[0], 1e-12)] if s[0] > 0 else s
    return float(s[-1] / s[0]) if s.size and s[0] > 0 else 0.0


def _holds_orientation(robot: Robot) -> bool:
    """Whether the IK also holds the frame's orientation (robots of 6 or more dofs)."""
    return robot.dof >= 6


def solve_pose(
    robot: Robot,
    frame: str,
    target: np.ndarray,
    guess: np.ndarray,
    rotation: np.ndarray | None = None,
    *,
    iterations: int = 100,
) -> np.ndarray:
    """Joint positions that put ``frame`` at ``target`` (m), from ``guess``.

    Minimum-norm Gauss-Newton steps (so a redundant robot moves as little as it can from
    ``guess``), clipped to the joint limits. With ``rotation`` (3 x 3) the frame's
    orientation is held too (log of the rotation error, rad).

    Raises:
        ReplearnError: the target is out of reach from ``guess``.
    """
    lim = robot.limits
    q = np.clip(np.asarray(guess, float).copy(), lim.lower, lim.upper)
    err = np.inf
    for _ in range(iterations):
        p = robot.frame_position(q, frame)
        J = robot.frame_jacobian(q, frame)
        e = target - p
        if rotation is not None:
            e_rot = pin.log3(rotation @ robot.frame_rotation(q, frame).T)
            e = np.concatenate([e, e_rot])
        else:
            J = J[:3]
        err = float(np.max(np.abs(e)))
        if err < _IK_TOLERANCE:
            return q
        step = np.linalg.lstsq(J, e, rcond=1e-10)[0]
        scale = min(1.0, 0.5 / max(float(np.max(np.abs(step))), 1e-300))
        q = np.clip(q + scale * step, lim.lower, lim.upper)
    raise ReplearnError(
        f"{robot.name}: cannot put '{frame}' at {np.round(target, 4).tolist()} m (missed by "
        f"{err:.3g}): out of reach or beyond the joint limits."
    )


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
        ReplearnError: the surface is out of reach.
    """
    q_ref = robot.reference.copy() if near is None else np.asarray(near, float)
    p = robot.frame_position(q_ref, frame)
    target = p - wall.depth(p) * wall.normal + wall.depth_for(force) * wall.normal
    rotation = robot.frame_rotation(q_ref, frame) if _holds_orientation(robot) else None
    lim = robot.limits
    lower = np.where(np.isfinite(lim.lower), lim.lower, -np.pi)
    upper = np.where(np.isfinite(lim.upper), lim.upper, np.pi)
    rng = np.random.default_rng(0)
    guesses = [q_ref] + [
        np.clip(q_ref + 0.6 * rng.standard_normal(robot.dof), lower, upper) for _ in range(tries)
    ]
    found = []
    last: ReplearnError | None = None
    for k, guess in enumerate(guesses):
        try:
            q = solve_pose(robot, frame, target, guess, rotation)
        except ReplearnError as exc:
            last = last or exc
            continue
        score = conditioning(robot, frame, q)
        if k == 0 and score >= WELL_CONDITIONED:
            return q
        found.append((score, -float(np.linalg.norm(q - q_ref)), k, q))
    if not found:
        raise ReplearnError(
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
        ReplearnError: the path leaves the robot's reach or joint limits.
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
        ReplearnError: even the shortest line leaves the reach or the limits.
    """
    a = robot.frame_position(q0, frame)
    tangent = np.eye(3) - np.outer(wall.normal, wall.normal)
    U, s, _ = np.linalg.svd(tangent @ robot.frame_jacobian(q0, frame)[:3])
    direction = U[:, 0]
    lead = int(np.argmax(np.abs(direction) > 1e-9))
    direction = direction * np.sign(direction[lead])
    if length is None:
        base = robot.frame_position(q0, robot.joint_names[0])
        length = float(np.clip(0.15 * np.linalg.norm(a - base), 0.05, 0.3))
    if not length > 0:
        raise ReplearnError(f"the line's length must be > 0 m; got {length}.")
    last: ReplearnError | None = None
    for k in range(4):
        step = length / 2**k

        def path(t: np.ndarray, step: float = step) -> np.ndarray:
            return a + np.outer(rest_to_rest(t, duration), step * direction)

        try:
            return path_trajectory(robot, frame, q0, path, duration, dt, "along-wall")
        except ReplearnError as exc:
            last = exc
    raise ReplearnError(
        f"{robot.name}: no line of {length:g} m down to {length / 8:g} m along the wall "
        f"stays within reach and the joint limits ({last})."
    )


def setup_from_option(
    robot: Robot,
    text: str,
    *,
    force: float | None = None,
    duration: float | None = None,
    dt: float = 1e-3,
) -> Setup:
    """The plant, motion and force of ``replearn run ROBOT --wall TEXT [--force F]``.

    The wall is :func:`parse_wall`'s. The start presses ``force`` N (default
    :data:`DEFAULT_FORCE`, 10 N, the thesis's) into it near the reference posture
    (:func:`start_on_wall`); the motion is :func:`line_along_wall` over ``duration``
    (default 2 s), pressing the same force all along: the desired force is ``force`` on
    every sample (the contact phase is the whole trial).

    Raises:
        ReplearnError: a bad wall text or force, or a wall out of reach.
    """
    wall, frame = parse_wall(text)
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
    return Setup(plant, traj, np.full((traj.t.size, 1), value), plant.info)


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
