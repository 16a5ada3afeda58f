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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from replearn.errors import ReplearnError
from replearn.model.robot import Robot
from replearn.options import expand
from replearn.plants.base import Measurement, Plant

#: K_e when the ``--wall`` text gives none, N/m (our choice: a stiff rubber pad; 10 N
#: presses it 1 mm). The thesis does not give its K_e.
DEFAULT_STIFFNESS = 1e4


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


@dataclass(frozen=True)
class WallContact:
    """A wall and the robot frame that presses on it: a contact plant's spec.

    Attributes:
        wall: the compliant surface.
        frame: the name of the robot frame that touches it.
    """

    wall: Wall
    frame: str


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

    kind = "contact"
    equations = expand("(9.6)", "(9.20)")

    @property
    def spec(self) -> WallContact:
        """What a controller may know: the wall (its plane and K_e) and the frame touching it."""
        return WallContact(self.wall, self.frame)

    @property
    def force_axes(self) -> np.ndarray:
        """The world direction of the measured force (the wall's normal), (1, 3)."""
        return self.wall.normal[None, :].copy()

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
